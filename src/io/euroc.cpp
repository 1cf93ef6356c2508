#include "io/euroc.h"

#include <cmath>
#include <filesystem>
#include <vector>

#include <yaml-cpp/yaml.h>

#include "io/dataset_base.h"
#include "io/image_decode.h"
#include "io/text_util.h"

namespace lumaslam::io {

namespace fs = std::filesystem;
using detail::quoteToken;

namespace {

std::string at(const std::string& name, const YAML::Mark& mark) {
  return mark.is_null() ? name : name + ":" + std::to_string(mark.line + 1);
}

// Reads a sequence of exactly `count` numbers (count 0: any length).
Result<std::vector<double>> numbers(const YAML::Node& root, const char* key,
                                    const std::string& name, std::size_t min_count,
                                    std::size_t max_count) {
  const YAML::Node node = root[key];
  if (!node) {
    return inputError(name + ": missing '" + key + "'");
  }
  if (!node.IsSequence() || node.size() < min_count || node.size() > max_count) {
    const std::string expected =
        min_count == max_count ? std::to_string(min_count)
                               : std::to_string(min_count) + " to " + std::to_string(max_count);
    return inputError(at(name, node.Mark()) + ": '" + key + "' must be a list of " + expected +
                      " numbers");
  }
  std::vector<double> out;
  for (const auto& v : node) {
    double d = 0.0;
    try {
      d = v.as<double>();
    } catch (const YAML::Exception&) {
      return inputError(at(name, v.Mark()) + ": '" + key + "' holds a value that is not a number");
    }
    if (!std::isfinite(d)) {
      return inputError(at(name, v.Mark()) + ": '" + key + "' holds a non-finite value");
    }
    out.push_back(d);
  }
  return out;
}

Result<std::string> text(const YAML::Node& root, const char* key, const std::string& name) {
  const YAML::Node node = root[key];
  if (!node) {
    return std::string();
  }
  try {
    return node.as<std::string>();
  } catch (const YAML::Exception&) {
    return inputError(at(name, node.Mark()) + ": '" + key + "' must be a string");
  }
}

}  // namespace

Result<CameraSpec> parseEurocSensorYaml(std::string_view yaml_text, const std::string& name) {
  // OpenCV's FileStorage writes "%YAML:1.0", which is not a valid YAML directive.
  std::string cleaned(yaml_text);
  if (cleaned.rfind("%YAML", 0) == 0) {
    cleaned[0] = '#';
  }
  YAML::Node root;
  try {
    root = YAML::Load(cleaned);
  } catch (const YAML::Exception& e) {
    return inputError(at(name, e.mark) + ": invalid YAML: " + e.msg);
  }
  if (!root.IsMap()) {
    return inputError(name + ": expected a YAML mapping (EuRoC sensor.yaml)");
  }
  try {
    auto model = text(root, "camera_model", name);
    if (!model) {
      return tl::unexpected(model.error());
    }
    if (!model->empty() && *model != "pinhole") {
      return inputError(at(name, root["camera_model"].Mark()) + ": camera_model " +
                        quoteToken(*model) + " is not supported (expected pinhole)");
    }
    auto resolution = numbers(root, "resolution", name, 2, 2);
    if (!resolution) {
      return tl::unexpected(resolution.error());
    }
    const double w = (*resolution)[0];
    const double h = (*resolution)[1];
    if (w <= 0 || h <= 0 || w != std::floor(w) || h != std::floor(h) || w > 1e6 || h > 1e6) {
      return inputError(at(name, root["resolution"].Mark()) +
                        ": resolution must be two positive integers");
    }
    auto intrinsics = numbers(root, "intrinsics", name, 4, 4);
    if (!intrinsics) {
      return tl::unexpected(intrinsics.error());
    }
    if ((*intrinsics)[0] <= 0 || (*intrinsics)[1] <= 0) {
      return inputError(at(name, root["intrinsics"].Mark()) +
                        ": focal lengths fu, fv must be positive");
    }
    auto dist_model = text(root, "distortion_model", name);
    if (!dist_model) {
      return tl::unexpected(dist_model.error());
    }
    CameraSpec spec;
    spec.width = static_cast<int>(w);
    spec.height = static_cast<int>(h);
    spec.output_width = spec.width;
    spec.output_height = spec.height;
    spec.params = *intrinsics;
    if (dist_model->empty() || *dist_model == "none") {
      spec.model = CameraModelKind::Pinhole;
      spec.rectify = RectifyMode::None;
      return spec;
    }
    std::size_t min_coeffs = 4;
    std::size_t max_coeffs = 4;
    if (*dist_model == "radial-tangential" || *dist_model == "radtan" ||
        *dist_model == "plumb_bob") {
      spec.model = CameraModelKind::RadTan;
      max_coeffs = 5;
    } else if (*dist_model == "equidistant" || *dist_model == "equi") {
      spec.model = CameraModelKind::KannalaBrandt;
    } else {
      return inputError(at(name, root["distortion_model"].Mark()) + ": distortion_model " +
                        quoteToken(*dist_model) +
                        " is not supported (expected radial-tangential, equidistant or none)");
    }
    auto coeffs = numbers(root, "distortion_coefficients", name, min_coeffs, max_coeffs);
    if (!coeffs) {
      return tl::unexpected(coeffs.error());
    }
    spec.params.insert(spec.params.end(), coeffs->begin(), coeffs->end());
    spec.rectify = RectifyMode::Crop;
    return spec;
  } catch (const YAML::Exception& e) {  // yaml-cpp throws on unexpected node types
    return inputError(at(name, e.mark) + ": " + e.msg);
  }
}

Result<CameraSpec> readEurocSensorYaml(const std::string& path) {
  auto content = detail::readTextFile(path);
  if (!content) {
    return tl::unexpected(content.error());
  }
  return parseEurocSensorYaml(*content, path);
}

namespace {

// Thread-safety: thread-bound (see Dataset).
class EurocDataset final : public detail::DatasetBase {
 public:
  [[nodiscard]] DatasetFormat format() const override { return DatasetFormat::EurocAsl; }

  Result<void> loadImage(std::size_t i, ImageView<std::uint8_t> dst) override {
    if (auto r = checkLoadArguments(i, dst); !r) {
      return r;
    }
    if (auto r = decoder_.readFile(paths_[i]); !r) {
      return r;
    }
    return decoder_.decode(paths_[i], dst);
  }

  static Result<std::unique_ptr<Dataset>> open(const std::string& cam_dir) {
    auto ds = std::make_unique<EurocDataset>();
    ds->path_ = cam_dir;
    const std::string csv_path = cam_dir + "/data.csv";
    const std::string yaml_path = cam_dir + "/sensor.yaml";
    auto camera = readEurocSensorYaml(yaml_path);
    if (!camera) {
      return tl::unexpected(camera.error());
    }
    ds->camera_ = std::move(*camera);

    auto csv = detail::readTextFile(csv_path);
    if (!csv) {
      return tl::unexpected(csv.error());
    }
    std::vector<int> lines;
    for (const auto& line : detail::splitLines(*csv)) {
      if (detail::isBlankOrComment(line.text)) {
        continue;
      }
      const std::string where = csv_path + ":" + std::to_string(line.number);
      const auto fields = detail::splitFields(line.text, ',');
      if (fields.size() != 2) {
        return inputError(where + ": expected 2 columns 'timestamp [ns],filename', got " +
                          std::to_string(fields.size()));
      }
      DatasetFrame f;
      if (!detail::parseInt64(fields[0], f.t_ns) || f.t_ns < 0) {
        return inputError(where + ": timestamp " + quoteToken(fields[0]) +
                          " is not a non-negative integer (nanoseconds)");
      }
      if (!ds->frames_.empty() && f.t_ns <= ds->frames_.back().t_ns) {
        return inputError(where + ": timestamp " + std::string(fields[0]) +
                          " ns is not after the previous one (" +
                          std::to_string(ds->frames_.back().t_ns) + " ns, line " +
                          std::to_string(lines.back()) + "): timestamps must strictly increase");
      }
      if (fields[1].empty()) {
        return inputError(where + ": empty file name");
      }
      f.name = std::string(fields[1]);
      ds->frames_.push_back(std::move(f));
      lines.push_back(line.number);
    }
    if (ds->frames_.empty()) {
      return inputError(csv_path + ": no frames");
    }

    // Check every image now: a sequence that stops at frame 812 should fail before frame 0.
    std::size_t missing = 0;
    std::size_t first_missing = 0;
    std::error_code ec;
    ds->paths_.reserve(ds->frames_.size());
    for (std::size_t i = 0; i < ds->frames_.size(); ++i) {
      ds->paths_.push_back(cam_dir + "/data/" + ds->frames_[i].name);
      if (!fs::is_regular_file(ds->paths_.back(), ec)) {
        if (missing == 0) {
          first_missing = i;
        }
        ++missing;
      }
    }
    if (missing > 0) {
      return inputError(
          cam_dir + "/data: " + std::to_string(missing) + " of " +
          std::to_string(ds->frames_.size()) +
          " images listed in data.csv are missing (first: " + ds->frames_[first_missing].name +
          ", " + csv_path + ":" + std::to_string(lines[first_missing]) + ")");
    }

    ImageU8 probe(ds->camera_.width, ds->camera_.height);
    if (auto r = ds->loadImage(0, probe.view()); !r) {
      return tl::unexpected(
          Error{r.error().kind, r.error().message + " (checked against " + yaml_path + ")"});
    }
    return std::unique_ptr<Dataset>(std::move(ds));
  }

 private:
  std::vector<std::string> paths_;
  detail::GreyDecoder decoder_;
};

}  // namespace

Result<std::unique_ptr<Dataset>> openEurocCamera(const std::string& cam_dir) {
  return EurocDataset::open(cam_dir);
}

}  // namespace lumaslam::io
