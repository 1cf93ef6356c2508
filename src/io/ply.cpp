#include "io/ply.h"

#include <cstring>
#include <string_view>

#include "io/atomic_file.h"
#include "io/text_util.h"

namespace lumaslam::io {

namespace {

static_assert(sizeof(float) == 4, "PLY float is 32-bit IEEE");

void putFloat(std::string& out, float v) {
  std::uint32_t bits = 0;
  std::memcpy(&bits, &v, sizeof(bits));
  for (int b = 0; b < 4; ++b) {  // little-endian regardless of the host
    out += static_cast<char>((bits >> (8 * b)) & 0xFFU);
  }
}

float getFloat(const unsigned char* p) {
  const std::uint32_t bits =
      static_cast<std::uint32_t>(p[0]) | (static_cast<std::uint32_t>(p[1]) << 8U) |
      (static_cast<std::uint32_t>(p[2]) << 16U) | (static_cast<std::uint32_t>(p[3]) << 24U);
  float v = 0.0F;
  std::memcpy(&v, &bits, sizeof(v));
  return v;
}

// A float property where a byte is expected is clamped: casting an out-of-range float is UB.
std::uint8_t toByte(float v) {
  if (!(v > 0.0F)) {
    return 0;
  }
  return v >= 255.0F ? std::uint8_t{255} : static_cast<std::uint8_t>(v);
}

}  // namespace

Result<void> writePly(const std::string& path, const PointCloud& cloud) {
  const std::size_t n = cloud.positions.size();
  const bool with_normals = !cloud.normals.empty();
  const bool with_colours = !cloud.colours.empty();
  if (cloud.intensities.size() != n || (with_normals && cloud.normals.size() != n) ||
      (with_colours && cloud.colours.size() != n)) {
    return makeError(ErrorKind::Internal, path + ": point cloud arrays differ in size");
  }
  auto w = AtomicFileWriter::open(path);
  if (!w) {
    return tl::unexpected(w.error());
  }
  std::string header = "ply\nformat binary_little_endian 1.0\ncomment lumaslam map\n";
  header += "element vertex " + std::to_string(n) + "\n";
  header += "property float x\nproperty float y\nproperty float z\n";
  if (with_normals) {
    header += "property float nx\nproperty float ny\nproperty float nz\n";
  }
  header += "property uchar intensity\n";
  if (with_colours) {
    header += "property uchar red\nproperty uchar green\nproperty uchar blue\n";
  }
  header += "end_header\n";
  w->write(header);

  // Records go out in blocks so that a large map streams instead of doubling in memory.
  constexpr std::size_t kBlock = 4096;
  std::string block;
  for (std::size_t i = 0; i < n; ++i) {
    for (int k = 0; k < 3; ++k) {
      putFloat(block, cloud.positions[i][k]);
    }
    if (with_normals) {
      for (int k = 0; k < 3; ++k) {
        putFloat(block, cloud.normals[i][k]);
      }
    }
    block += static_cast<char>(cloud.intensities[i]);
    if (with_colours) {
      for (const std::uint8_t c : cloud.colours[i]) {
        block += static_cast<char>(c);
      }
    }
    if ((i + 1) % kBlock == 0) {
      w->write(block);
      block.clear();
    }
  }
  w->write(block);
  return w->commit();
}

Result<PointCloud> readPly(const std::string& path) {
  auto content = detail::readTextFile(path);
  if (!content) {
    return tl::unexpected(content.error());
  }
  const std::string& data = *content;
  constexpr std::string_view kEnd = "end_header\n";
  const std::size_t end = data.find(kEnd);
  if (data.rfind("ply\n", 0) != 0 || end == std::string::npos) {
    return inputError(path + ":1: not a PLY file (expected 'ply' ... 'end_header')");
  }
  struct Property {
    std::string name;
    bool is_float = false;
    std::size_t offset = 0;
  };
  std::vector<Property> props;
  std::size_t record = 0;
  std::size_t count = 0;
  bool in_vertex = false;
  bool seen_vertex = false;
  for (const auto& line : detail::splitLines(std::string_view(data).substr(0, end))) {
    const std::string at = path + ":" + std::to_string(line.number);
    const auto tok = detail::splitWhitespace(line.text);
    if (tok.empty() || tok[0] == "ply" || tok[0] == "comment" || tok[0] == "obj_info") {
      continue;
    }
    if (tok[0] == "format") {
      if (tok.size() != 3 || tok[1] != "binary_little_endian") {
        return inputError(at + ": only 'format binary_little_endian 1.0' is supported");
      }
    } else if (tok[0] == "element") {
      if (tok.size() != 3) {
        return inputError(at + ": expected 'element <name> <count>'");
      }
      if (seen_vertex) {
        return inputError(at + ": only a single 'vertex' element is supported");
      }
      in_vertex = tok[1] == "vertex";
      seen_vertex = in_vertex;
      std::int64_t c = 0;
      if (!in_vertex || !detail::parseInt64(tok[2], c) || c < 0) {
        return inputError(at + ": expected 'element vertex <count>'");
      }
      count = static_cast<std::size_t>(c);
    } else if (tok[0] == "property") {
      if (!in_vertex || tok.size() != 3 ||
          (tok[1] != "float" && tok[1] != "float32" && tok[1] != "uchar" && tok[1] != "uint8")) {
        return inputError(at + ": only float and uchar vertex properties are supported");
      }
      const bool is_float = tok[1] == "float" || tok[1] == "float32";
      props.push_back({std::string(tok[2]), is_float, record});
      record += is_float ? 4 : 1;
    } else {
      return inputError(at + ": unexpected header line " + detail::quoteToken(line.text));
    }
  }
  const std::size_t body = end + kEnd.size();
  if (data.size() - body != count * record) {
    return inputError(path + ": body holds " + std::to_string(data.size() - body) +
                      " bytes, the header announces " + std::to_string(count) + " vertices of " +
                      std::to_string(record) + " bytes");
  }
  const auto find = [&](std::string_view name) -> const Property* {
    for (const auto& p : props) {
      if (p.name == name) {
        return &p;
      }
    }
    return nullptr;
  };
  const Property* xyz[3] = {find("x"), find("y"), find("z")};
  const Property* nxyz[3] = {find("nx"), find("ny"), find("nz")};
  const Property* rgb[3] = {find("red"), find("green"), find("blue")};
  const Property* intensity = find("intensity");
  for (const Property* p : xyz) {
    if (p == nullptr || !p->is_float) {
      return inputError(path + ": vertices need float x, y and z");
    }
  }
  const bool with_normals = nxyz[0] && nxyz[1] && nxyz[2];
  const bool with_colours = rgb[0] && rgb[1] && rgb[2];
  PointCloud cloud;
  cloud.positions.resize(count);
  cloud.intensities.resize(count, 0);
  if (with_normals) {
    cloud.normals.resize(count);
  }
  if (with_colours) {
    cloud.colours.resize(count);
  }
  const auto* base = reinterpret_cast<const unsigned char*>(data.data() + body);
  const auto value = [](const unsigned char* rec, const Property* p) {
    return p->is_float ? getFloat(rec + p->offset) : static_cast<float>(rec[p->offset]);
  };
  for (std::size_t i = 0; i < count; ++i) {
    const unsigned char* rec = base + i * record;
    for (int k = 0; k < 3; ++k) {
      cloud.positions[i][k] = value(rec, xyz[k]);
      if (with_normals) {
        cloud.normals[i][k] = value(rec, nxyz[k]);
      }
      if (with_colours) {
        cloud.colours[i][static_cast<std::size_t>(k)] = toByte(value(rec, rgb[k]));
      }
    }
    if (intensity != nullptr) {
      cloud.intensities[i] = toByte(value(rec, intensity));
    }
  }
  return cloud;
}

}  // namespace lumaslam::io
