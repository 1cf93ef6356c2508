#include "eval/inputs.h"

#include <cerrno>
#include <charconv>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>
#include <sstream>
#include <system_error>

#include <fmt/format.h>

#include "io/tum_monovo.h"

namespace lumaslam::eval {
namespace {

namespace fs = std::filesystem;

Result<std::string> readText(const std::string& path) {
  std::error_code ec;
  if (!fs::exists(path, ec)) {
    return inputError(path + ": no such file");
  }
  if (fs::is_directory(path, ec)) {
    return inputError(path + ": is a directory, expected a file");
  }
  std::ifstream in(path, std::ios::binary);
  if (!in) {
    const int err = errno;
    return inputError(path + ": cannot open" +
                      (err != 0 ? ": " + std::error_code(err, std::generic_category()).message()
                                : std::string()));
  }
  std::ostringstream ss;
  ss << in.rdbuf();
  if (in.bad()) {
    return inputError(path + ": read error");
  }
  return std::move(ss).str();
}

bool isBlank(char c) {
  return c == ' ' || c == '\t' || c == '\r';
}

// The first line that is neither blank nor a comment, with its 1-based number (0: none).
std::pair<std::string_view, int> firstDataLine(std::string_view text) {
  int number = 0;
  std::size_t pos = 0;
  while (pos <= text.size()) {
    const std::size_t end = std::min(text.find('\n', pos), text.size());
    std::string_view line = text.substr(pos, end - pos);
    ++number;
    std::size_t k = 0;
    while (k < line.size() && isBlank(line[k])) {
      ++k;
    }
    if (k < line.size() && line[k] != '#') {
      return {line, number};
    }
    if (end >= text.size()) {
      break;
    }
    pos = end + 1;
  }
  return {{}, 0};
}

std::vector<std::string_view> splitBlanks(std::string_view s) {
  std::vector<std::string_view> out;
  std::size_t i = 0;
  while (i < s.size()) {
    while (i < s.size() && isBlank(s[i])) {
      ++i;
    }
    std::size_t j = i;
    while (j < s.size() && !isBlank(s[j])) {
      ++j;
    }
    if (j > i) {
      out.push_back(s.substr(i, j - i));
    }
    i = j;
  }
  return out;
}

bool parseNumber(std::string_view s, double& out) {
  if (!s.empty() && s.front() == '+') {
    s.remove_prefix(1);
  }
  const auto [ptr, ec] = std::from_chars(s.data(), s.data() + s.size(), out);
  return ec == std::errc() && ptr == s.data() + s.size() && std::isfinite(out);
}

Result<LoadedTrajectory> loadFile(const std::string& given, const std::string& file,
                                  TrajectorySource source, const std::string& times_path) {
  auto text = readText(file);
  if (!text) {
    return tl::unexpected(text.error());
  }
  auto format = detectTrajectoryFormat(*text, file);
  if (!format) {
    return tl::unexpected(format.error());
  }
  if (!times_path.empty() && *format != TrajectoryFormat::Kitti) {
    return usageError(
        fmt::format("{}: a times file ({}) only applies to KITTI poses; this is a {} "
                    "file with its own timestamps",
                    file, times_path, toString(*format)));
  }
  Result<io::Trajectory> poses;
  switch (*format) {
    case TrajectoryFormat::Tum:
      poses = io::parseTumTrajectory(*text, file);
      break;
    case TrajectoryFormat::Kitti: {
      std::string times_text;
      if (!times_path.empty()) {
        auto t = readText(times_path);
        if (!t) {
          return tl::unexpected(t.error());
        }
        times_text = std::move(*t);
      }
      poses = io::parseKittiTrajectory(*text, file, times_text, times_path);
      break;
    }
    case TrajectoryFormat::Euroc:
      poses = io::parseEurocTrajectory(*text, file);
      break;
  }
  if (!poses) {
    return tl::unexpected(poses.error());
  }
  if (poses->empty()) {
    return inputError(file + ": no poses");
  }
  LoadedTrajectory t;
  t.poses = std::move(*poses);
  t.path = given;
  t.file = file;
  t.format = *format;
  t.source = source;
  t.times_file = times_path;
  return t;
}

Result<ExposureList> exposuresFromTimes(const std::string& path) {
  auto entries = io::readTimesFile(path);
  if (!entries) {
    return tl::unexpected(entries.error());
  }
  ExposureList list;
  list.file = path;
  for (const auto& e : *entries) {
    if (!e.exposure_ms) {
      return list;  // a 2-column times.txt: exposures unknown (the reader enforces all or none)
    }
    list.t_ns.push_back(e.t_ns);
    list.exposure_ms.push_back(*e.exposure_ms);
  }
  return list;
}

Result<void> loadCalibrationFiles(const std::string& dir, PhotometricFolder& out) {
  std::error_code ec;
  const std::string pcalib = (fs::path(dir) / "pcalib.txt").string();
  const std::string vignette = (fs::path(dir) / "vignette.png").string();
  if (fs::exists(pcalib, ec)) {
    auto g = io::readPcalib(pcalib);
    if (!g) {
      return tl::unexpected(g.error());
    }
    out.response = *g;
    out.response_file = pcalib;
  }
  if (fs::exists(vignette, ec)) {
    auto v = io::readVignette(vignette);
    if (!v) {
      return tl::unexpected(v.error());
    }
    out.vignette = std::move(*v);
    out.vignette_file = vignette;
  }
  return ok();
}

Result<void> checkDirectory(const std::string& dir, const char* what) {
  std::error_code ec;
  if (!fs::exists(dir, ec)) {
    return inputError(fmt::format("{}: no such directory ({})", dir, what));
  }
  if (!fs::is_directory(dir, ec)) {
    return inputError(fmt::format("{}: not a directory ({})", dir, what));
  }
  return ok();
}

}  // namespace

std::string_view toString(TrajectoryFormat format) {
  switch (format) {
    case TrajectoryFormat::Tum:
      return "tum";
    case TrajectoryFormat::Kitti:
      return "kitti";
    case TrajectoryFormat::Euroc:
      return "euroc";
  }
  return "tum";
}

std::string_view toString(TrajectorySource source) {
  switch (source) {
    case TrajectorySource::File:
      return "file";
    case TrajectorySource::TumMonoVoFolder:
      return "tum_monovo_folder";
    case TrajectorySource::EurocFolder:
      return "euroc_folder";
  }
  return "file";
}

std::string LoadedTrajectory::description() const {
  std::string d;
  switch (format) {
    case TrajectoryFormat::Tum:
      d = "TUM trajectory";
      break;
    case TrajectoryFormat::Kitti:
      d = times_file.empty() ? "KITTI poses (no times file: t = index s)"
                             : "KITTI poses, times from " + times_file;
      break;
    case TrajectoryFormat::Euroc:
      d = "EuRoC csv";
      break;
  }
  if (source == TrajectorySource::TumMonoVoFolder) {
    d = "TUM monoVO / sim folder, " + d;
  } else if (source == TrajectorySource::EurocFolder) {
    d = "EuRoC folder, " + d;
  }
  return d + ", " + std::to_string(poses.size()) + " poses";
}

Result<TrajectoryFormat> detectTrajectoryFormat(std::string_view text, const std::string& name) {
  const auto [line, number] = firstDataLine(text);
  if (number == 0) {
    return inputError(name + ": no poses (only blank or comment lines)");
  }
  if (line.find(',') != std::string_view::npos) {
    return TrajectoryFormat::Euroc;
  }
  const std::size_t columns = splitBlanks(line).size();
  if (columns == 12) {
    return TrajectoryFormat::Kitti;
  }
  if (columns == 8) {
    return TrajectoryFormat::Tum;
  }
  return inputError(fmt::format(
      "{}:{}: cannot tell the trajectory format from {} columns (TUM has 8 't tx ty tz qx qy qz "
      "qw', KITTI 12 (3x4 [R|t]), EuRoC is comma-separated)",
      name, number, columns));
}

Result<LoadedTrajectory> loadTrajectory(const std::string& path, const std::string& times_path) {
  std::error_code ec;
  if (!fs::exists(path, ec)) {
    return inputError(path + ": no such file or directory");
  }
  if (!fs::is_directory(path, ec)) {
    return loadFile(path, path, TrajectorySource::File, times_path);
  }
  const fs::path dir(path);
  if (fs::exists(dir / "groundtruth.txt", ec)) {
    if (!times_path.empty()) {
      return usageError(
          fmt::format("{}: a times file ({}) only applies to KITTI poses", path, times_path));
    }
    return loadFile(path, (dir / "groundtruth.txt").string(), TrajectorySource::TumMonoVoFolder,
                    {});
  }
  for (const fs::path& candidate : {dir / "state_groundtruth_estimate0" / "data.csv",
                                    dir / "mav0" / "state_groundtruth_estimate0" / "data.csv"}) {
    if (fs::exists(candidate, ec)) {
      if (!times_path.empty()) {
        return usageError(
            fmt::format("{}: a times file ({}) only applies to KITTI poses", path, times_path));
      }
      return loadFile(path, candidate.string(), TrajectorySource::EurocFolder, {});
    }
  }
  return inputError(path +
                    ": a folder without groundtruth.txt (TUM monoVO / sim) or "
                    "state_groundtruth_estimate0/data.csv (EuRoC)");
}

Result<ExposureList> parseExposuresFile(std::string_view text, const std::string& name) {
  ExposureList list;
  list.file = name;
  std::size_t columns = 0;
  int number = 0;
  std::size_t pos = 0;
  while (pos < text.size()) {
    const std::size_t end = std::min(text.find('\n', pos), text.size());
    const std::string_view line = text.substr(pos, end - pos);
    pos = end + 1;
    ++number;
    const auto tokens = splitBlanks(line);
    if (tokens.empty() || tokens.front().front() == '#') {
      continue;
    }
    const std::string at = fmt::format("{}:{}", name, number);
    if (tokens.size() < 2 || tokens.size() > 4) {
      return inputError(fmt::format(
          "{}: expected 'id t_s exposure_ms [exposure_ms_metadata]' or 't_s exposure_ms', got {} "
          "columns",
          at, tokens.size()));
    }
    if (columns == 0) {
      columns = tokens.size();
    } else if (tokens.size() != columns) {
      return inputError(
          fmt::format("{}: {} columns, but earlier lines have {}", at, tokens.size(), columns));
    }
    // 4 columns: lumaslam's exposures.txt, whose 3rd column is the estimate.
    const std::size_t first = tokens.size() == 4 ? 1 : tokens.size() - 2;
    double t_s = 0.0;
    double e_ms = 0.0;
    if (!parseNumber(tokens[first], t_s)) {
      return inputError(fmt::format("{}: timestamp '{}' is not a number", at, tokens[first]));
    }
    if (!parseNumber(tokens[first + 1], e_ms) || !(e_ms > 0.0)) {
      return inputError(
          fmt::format("{}: exposure '{}' is not a positive number", at, tokens[first + 1]));
    }
    const auto t_ns = static_cast<std::int64_t>(std::llround(t_s * 1e9));
    if (!list.t_ns.empty() && t_ns <= list.t_ns.back()) {
      return inputError(fmt::format("{}: timestamp {} s is not after the previous one", at, t_s));
    }
    list.t_ns.push_back(t_ns);
    list.exposure_ms.push_back(e_ms);
  }
  if (list.t_ns.empty()) {
    return inputError(name + ": no exposures");
  }
  return list;
}

Result<PhotometricFolder> loadPhotometricTruth(const std::string& dir) {
  if (auto r = checkDirectory(dir, "photometric truth"); !r) {
    return tl::unexpected(r.error());
  }
  PhotometricFolder f;
  f.dir = dir;
  if (auto r = loadCalibrationFiles(dir, f); !r) {
    return tl::unexpected(r.error());
  }
  std::error_code ec;
  const std::string times = (fs::path(dir) / "times.txt").string();
  if (fs::exists(times, ec)) {
    auto e = exposuresFromTimes(times);
    if (!e) {
      return tl::unexpected(e.error());
    }
    if (!e->t_ns.empty()) {
      f.exposures = std::move(*e);
    }
  }
  return f;
}

Result<PhotometricFolder> loadPhotometricEstimate(const std::string& dir) {
  if (auto r = checkDirectory(dir, "--calib"); !r) {
    return tl::unexpected(r.error());
  }
  PhotometricFolder f;
  f.dir = dir;
  if (auto r = loadCalibrationFiles(dir, f); !r) {
    return tl::unexpected(r.error());
  }
  std::error_code ec;
  const std::string exposures = (fs::path(dir) / "exposures.txt").string();
  if (fs::exists(exposures, ec)) {
    auto text = readText(exposures);
    if (!text) {
      return tl::unexpected(text.error());
    }
    auto e = parseExposuresFile(*text, exposures);
    if (!e) {
      return tl::unexpected(e.error());
    }
    f.exposures = std::move(*e);
  }
  const std::string calibration = (fs::path(dir) / "calibration.json").string();
  if (fs::exists(calibration, ec)) {
    auto text = readText(calibration);
    if (!text) {
      return tl::unexpected(text.error());
    }
    const auto j = nlohmann::json::parse(*text, nullptr, false);
    if (j.is_discarded() || !j.is_object()) {
      return inputError(calibration + ": not valid JSON");
    }
    const auto response = j.find("response");
    if (response != j.end() && response->is_object()) {
      const auto seen = response->find("observed_levels");
      if (seen != response->end() && !seen->is_null()) {
        if (!seen->is_array() || seen->size() != 2 || !(*seen)[0].is_number_integer() ||
            !(*seen)[1].is_number_integer() || (*seen)[0].get<int>() < 0 ||
            (*seen)[0].get<int>() > (*seen)[1].get<int>() || (*seen)[1].get<int>() > 255) {
          return inputError(calibration +
                            ": response.observed_levels: expected [lo, hi], 0 <= lo <= hi <= 255");
        }
        f.observed_lo = (*seen)[0].get<int>();
        f.observed_hi = (*seen)[1].get<int>();
      }
    }
    const auto vignette = j.find("vignette");
    if (vignette != j.end() && vignette->is_object()) {
      const auto radius = vignette->find("observed_radius");
      if (radius != vignette->end() && !radius->is_null()) {
        if (!radius->is_number() || !(radius->get<double>() > 0.0) || radius->get<double>() > 1.0) {
          return inputError(calibration +
                            ": vignette.observed_radius: expected a number in (0, 1]");
        }
        f.observed_radius = radius->get<double>();
      }
    }
  }
  if (!f.response && !f.vignette && !f.exposures) {
    return inputError(dir + ": none of pcalib.txt, vignette.png, exposures.txt is there");
  }
  return f;
}

}  // namespace lumaslam::eval
