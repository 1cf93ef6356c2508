#include "io/camera_file.h"

#include <cctype>
#include <cmath>
#include <optional>
#include <vector>

#include "io/atomic_file.h"
#include "io/text_util.h"

namespace lumaslam::io {

using detail::quoteToken;
using detail::TextLine;

namespace {

bool equalsIgnoreCase(std::string_view a, std::string_view b) {
  if (a.size() != b.size()) {
    return false;
  }
  for (std::size_t i = 0; i < a.size(); ++i) {
    if (std::tolower(static_cast<unsigned char>(a[i])) !=
        std::tolower(static_cast<unsigned char>(b[i]))) {
      return false;
    }
  }
  return true;
}

std::string where(const std::string& name, int line) {
  return name + ":" + std::to_string(line);
}

// Parses tokens [first, end) as finite numbers.
Result<std::vector<double>> parseNumbers(const std::vector<std::string_view>& tokens,
                                         std::size_t first, const std::string& name, int line) {
  std::vector<double> out;
  for (std::size_t i = first; i < tokens.size(); ++i) {
    double v = 0.0;
    if (!detail::parseDouble(tokens[i], v) || !std::isfinite(v)) {
      return inputError(where(name, line) + ": value " + std::to_string(i - first + 1) + " " +
                        quoteToken(tokens[i]) + " is not a finite number");
    }
    out.push_back(v);
  }
  return out;
}

Result<std::pair<int, int>> parseSize(const TextLine& line, const std::string& name,
                                      const char* what) {
  const auto tokens = detail::splitWhitespace(line.text);
  int w = 0;
  int h = 0;
  if (tokens.size() != 2 || !detail::parseInt(tokens[0], w) || !detail::parseInt(tokens[1], h)) {
    return inputError(where(name, line.number) + ": expected " + what +
                      " 'width height' (2 integers), got " + quoteToken(detail::trim(line.text)));
  }
  if (w <= 0 || h <= 0) {
    return inputError(where(name, line.number) + ": " + what + " " + std::to_string(w) + "x" +
                      std::to_string(h) + " must be positive");
  }
  return std::pair{w, h};
}

// DSO's relative intrinsics -> absolute pixels, pixel-centre convention.
void relativeToAbsolute(std::vector<double>& p, int width, int height) {
  p[0] *= width;
  p[1] *= height;
  p[2] = p[2] * width - 0.5;
  p[3] = p[3] * height - 0.5;
}

bool hasDistortion(const CameraSpec& spec) {
  for (std::size_t i = 4; i < spec.params.size(); ++i) {
    if (spec.params[i] != 0.0) {
      return true;
    }
  }
  return false;
}

struct ModelLine {
  CameraModelKind kind = CameraModelKind::Pinhole;
  std::vector<double> params;
};

Result<ModelLine> parseModelLine(const TextLine& line, const std::string& name) {
  const auto tokens = detail::splitWhitespace(line.text);
  const std::string at = where(name, line.number);
  if (tokens.empty()) {
    return inputError(at + ": empty, expected a camera model line such as 'Pinhole fx fy cx cy 0'");
  }
  double probe = 0.0;
  if (detail::parseDouble(tokens[0], probe)) {
    // DSO's legacy unnamed forms.
    auto nums = parseNumbers(tokens, 0, name, line.number);
    if (!nums) {
      return tl::unexpected(nums.error());
    }
    if (nums->size() == 5) {
      if ((*nums)[4] == 0.0) {
        nums->pop_back();
        return ModelLine{CameraModelKind::Pinhole, std::move(*nums)};
      }
      return ModelLine{CameraModelKind::Fov, std::move(*nums)};
    }
    if (nums->size() == 8) {
      return ModelLine{CameraModelKind::RadTan, std::move(*nums)};
    }
    return inputError(at + ": expected a model name (Pinhole, RadTan, FOV, KannalaBrandt, " +
                      "EquiDistant) or 5 numbers 'fx fy cx cy omega', got " +
                      std::to_string(nums->size()) + " numbers");
  }

  const std::string_view model = tokens[0];
  CameraModelKind kind = CameraModelKind::Pinhole;
  std::size_t min_count = 0;
  std::size_t max_count = 0;
  const char* layout = "";
  if (equalsIgnoreCase(model, "Pinhole")) {
    kind = CameraModelKind::Pinhole;
    min_count = 4;
    max_count = 5;
    layout = "fx fy cx cy 0";
  } else if (equalsIgnoreCase(model, "RadTan")) {
    kind = CameraModelKind::RadTan;
    min_count = 8;
    max_count = 9;
    layout = "fx fy cx cy k1 k2 p1 p2 [k3]";
  } else if (equalsIgnoreCase(model, "FOV")) {
    kind = CameraModelKind::Fov;
    min_count = 5;
    max_count = 5;
    layout = "fx fy cx cy omega";
  } else if (equalsIgnoreCase(model, "KannalaBrandt") || equalsIgnoreCase(model, "EquiDistant")) {
    kind = CameraModelKind::KannalaBrandt;
    min_count = 8;
    max_count = 8;
    layout = "fx fy cx cy k1 k2 k3 k4";
  } else {
    return inputError(at + ": unknown camera model " + quoteToken(model) +
                      " (expected Pinhole, RadTan, FOV, KannalaBrandt or EquiDistant)");
  }
  auto nums = parseNumbers(tokens, 1, name, line.number);
  if (!nums) {
    return tl::unexpected(nums.error());
  }
  if (nums->size() < min_count || nums->size() > max_count) {
    return inputError(at + ": " + std::string(model) + " expects '" + layout + "', got " +
                      std::to_string(nums->size()) + " values");
  }
  if (kind == CameraModelKind::Pinhole && nums->size() == 5) {
    if ((*nums)[4] != 0.0) {
      return inputError(at + ": Pinhole's 5th value must be 0, got " +
                        detail::formatDouble((*nums)[4]) + " (did you mean FOV?)");
    }
    nums->pop_back();
  }
  if (kind == CameraModelKind::Fov && (*nums)[4] == 0.0) {
    nums->pop_back();
    kind = CameraModelKind::Pinhole;
  }
  return ModelLine{kind, std::move(*nums)};
}

}  // namespace

int cameraParamCount(CameraModelKind kind) {
  switch (kind) {
    case CameraModelKind::Pinhole:
      return 4;
    case CameraModelKind::Fov:
      return 5;
    case CameraModelKind::RadTan:
    case CameraModelKind::KannalaBrandt:
      return 8;
  }
  return 0;
}

Result<CameraSpec> parseCameraFile(std::string_view text, const std::string& name) {
  std::vector<TextLine> lines = detail::splitLines(text);
  while (!lines.empty() && detail::trim(lines.back().text).empty()) {
    lines.pop_back();
  }
  if (lines.size() < 4) {
    const int missing = static_cast<int>(lines.size()) + 1;
    static constexpr const char* kWhat[] = {"the camera model", "the input size 'width height'",
                                            "'crop', 'full', 'none' or 'fx fy cx cy 0'",
                                            "the output size 'width height'"};
    return inputError(where(name, missing) + ": missing line " + std::to_string(missing) + " (" +
                      kWhat[missing - 1] + "); camera.txt has 4 lines");
  }
  if (lines.size() > 4) {
    return inputError(where(name, lines[4].number) + ": unexpected extra line " +
                      quoteToken(detail::trim(lines[4].text)) + "; camera.txt has 4 lines");
  }

  auto model = parseModelLine(lines[0], name);
  if (!model) {
    return tl::unexpected(model.error());
  }
  auto in_size = parseSize(lines[1], name, "input size");
  if (!in_size) {
    return tl::unexpected(in_size.error());
  }
  auto out_size = parseSize(lines[3], name, "output size");
  if (!out_size) {
    return tl::unexpected(out_size.error());
  }

  CameraSpec spec;
  spec.model = model->kind;
  spec.params = std::move(model->params);
  spec.width = in_size->first;
  spec.height = in_size->second;
  spec.output_width = out_size->first;
  spec.output_height = out_size->second;
  if (spec.params[2] < 1.0 && spec.params[3] < 1.0) {
    relativeToAbsolute(spec.params, spec.width, spec.height);
  }
  if (spec.params[0] <= 0.0 || spec.params[1] <= 0.0) {
    return inputError(where(name, lines[0].number) + ": focal lengths must be positive, got fx " +
                      detail::formatDouble(spec.params[0]) + ", fy " +
                      detail::formatDouble(spec.params[1]));
  }

  const TextLine& l3 = lines[2];
  const auto tokens = detail::splitWhitespace(l3.text);
  const std::string at3 = where(name, l3.number);
  if (tokens.size() == 1 && equalsIgnoreCase(tokens[0], "crop")) {
    spec.rectify = RectifyMode::Crop;
  } else if (tokens.size() == 1 && equalsIgnoreCase(tokens[0], "full")) {
    spec.rectify = RectifyMode::Full;
  } else if (tokens.size() == 1 && equalsIgnoreCase(tokens[0], "none")) {
    if (hasDistortion(spec)) {
      return inputError(at3 + ": 'none' keeps the input image as is, which needs a model " +
                        "without distortion, but line 1 is " + toString(spec.model) +
                        " with distortion; use 'crop' or 'full'");
    }
    spec.rectify = RectifyMode::None;
  } else {
    std::vector<double> out;
    bool numeric = tokens.size() == 4 || tokens.size() == 5;
    for (std::size_t i = 0; numeric && i < tokens.size(); ++i) {
      double v = 0.0;
      numeric = detail::parseDouble(tokens[i], v) && std::isfinite(v);
      out.push_back(v);
    }
    if (!numeric) {
      return inputError(at3 + ": expected 'crop', 'full', 'none' or 5 numbers, got " +
                        quoteToken(detail::trim(l3.text)));
    }
    if (out.size() == 5 && out[4] != 0.0) {
      return inputError(at3 + ": the explicit output pinhole's 5th value must be 0, got " +
                        detail::formatDouble(out[4]));
    }
    out.resize(4);
    if (out[2] < 1.0 && out[3] < 1.0) {
      relativeToAbsolute(out, spec.output_width, spec.output_height);
    }
    if (out[0] <= 0.0 || out[1] <= 0.0) {
      return inputError(at3 + ": output focal lengths must be positive");
    }
    spec.rectify = RectifyMode::Explicit;
    spec.output_params = std::move(out);
  }
  return spec;
}

Result<CameraSpec> readCameraFile(const std::string& path) {
  auto text = detail::readTextFile(path);
  if (!text) {
    return tl::unexpected(text.error());
  }
  return parseCameraFile(*text, path);
}

Result<std::string> formatCameraFile(const CameraSpec& spec) {
  const auto n = static_cast<std::size_t>(cameraParamCount(spec.model));
  const bool k3 = spec.model == CameraModelKind::RadTan && spec.params.size() == n + 1;
  if (spec.params.size() != n && !k3) {
    return makeError(ErrorKind::Internal, std::string("camera.txt writer: ") +
                                              toString(spec.model) + " needs " + std::to_string(n) +
                                              " parameters, got " +
                                              std::to_string(spec.params.size()));
  }
  if (spec.params[2] < 1.0 && spec.params[3] < 1.0) {
    return makeError(ErrorKind::Internal,
                     "camera.txt writer: cx and cy both < 1 would be read back as relative");
  }
  if (spec.width <= 0 || spec.height <= 0) {
    return makeError(ErrorKind::Internal, "camera.txt writer: image size must be positive");
  }
  std::string out = toString(spec.model);
  for (const double v : spec.params) {
    out += ' ';
    detail::appendDouble(out, v);
  }
  if (spec.model == CameraModelKind::Pinhole) {
    out += " 0";  // DSO's Pinhole line has a 5th value
  }
  out += '\n';
  out += std::to_string(spec.width) + " " + std::to_string(spec.height) + "\n";
  switch (spec.rectify) {
    case RectifyMode::Crop:
      out += "crop\n";
      break;
    case RectifyMode::Full:
      out += "full\n";
      break;
    case RectifyMode::None:
      out += "none\n";
      break;
    case RectifyMode::Explicit:
      if (spec.output_params.size() != 4 ||
          (spec.output_params[2] < 1.0 && spec.output_params[3] < 1.0)) {
        return makeError(ErrorKind::Internal,
                         "camera.txt writer: explicit output needs absolute fx fy cx cy");
      }
      for (const double v : spec.output_params) {
        detail::appendDouble(out, v);
        out += ' ';
      }
      out += "0\n";
      break;
  }
  const int ow = spec.output_width > 0 ? spec.output_width : spec.width;
  const int oh = spec.output_height > 0 ? spec.output_height : spec.height;
  out += std::to_string(ow) + " " + std::to_string(oh) + "\n";
  return out;
}

Result<void> writeCameraFile(const std::string& path, const CameraSpec& spec) {
  auto text = formatCameraFile(spec);
  if (!text) {
    return tl::unexpected(Error{text.error().kind, path + ": " + text.error().message});
  }
  return writeFileAtomic(path, *text);
}

}  // namespace lumaslam::io
