#pragma once
// What `lumaslam eval` reads: trajectories in any of the formats of io/trajectory.h, told apart
// by their content, and the photometric calibration files of a sequence or of a run. The only
// file of this module that touches the file system.
//
// Trajectory PATH may be
//   - a TUM monoVO / `lumaslam sim` folder: its groundtruth.txt (TUM format, camera-to-world);
//   - a EuRoC folder (mav0/ or its parent): state_groundtruth_estimate0/data.csv;
//   - a file, detected from its first data line: comma-separated -> EuRoC csv, 12 numbers ->
//     KITTI 3x4 poses, 8 numbers -> TUM. Anything else is an Input error naming file:line.
//
// Photometric folders: pcalib.txt (io::readPcalib), vignette.png (io::readVignette), and the
// exposures: times.txt "id t_s exposure_ms" for the truth; exposures.txt for an estimate, lines
// "id t_s exposure_ms" or "t_s exposure_ms" ('#' comments), one column count per file.
//
// Thread-safety: free functions, reentrant.

#include <cstdint>
#include <optional>
#include <string>
#include <string_view>
#include <vector>

#include "core/error.h"
#include "core/image.h"
#include "io/photometric_files.h"
#include "io/trajectory.h"

namespace lumaslam::eval {

enum class TrajectoryFormat { Tum, Kitti, Euroc };
std::string_view toString(TrajectoryFormat format);  // "tum", "kitti", "euroc"

enum class TrajectorySource { File, TumMonoVoFolder, EurocFolder };
std::string_view toString(TrajectorySource source);  // "file", "tum_monovo_folder", ...

struct LoadedTrajectory {
  io::Trajectory poses;  // not empty
  std::string path;      // as given
  std::string file;      // the file read (path itself, or the file inside the folder)
  TrajectoryFormat format = TrajectoryFormat::Tum;
  TrajectorySource source = TrajectorySource::File;
  std::string times_file;  // KITTI times file, if one was given
  // One line for people: "TUM trajectory", "KITTI poses (t = index s)", ...
  [[nodiscard]] std::string description() const;
};

// From the first line that is neither blank nor a '#' comment.
Result<TrajectoryFormat> detectTrajectoryFormat(std::string_view text, const std::string& name);

// times_path: a KITTI times file; a Usage error when given for anything but KITTI poses.
Result<LoadedTrajectory> loadTrajectory(const std::string& path,
                                        const std::string& times_path = {});

struct ExposureList {
  std::vector<std::int64_t> t_ns;
  std::vector<double> exposure_ms;
  std::string file;
};

// exposures.txt of a run: "id t_s exposure_ms", "t_s exposure_ms", or lumaslam's
// "id t_s exposure_ms_estimated exposure_ms_metadata" (the estimate is read) per line. Stamps need
// not be exact to the nanosecond: they are matched to the truth within a tolerance.
Result<ExposureList> parseExposuresFile(std::string_view text, const std::string& name);

struct PhotometricFolder {
  std::string dir;
  std::optional<io::InverseResponse> response;
  std::string response_file;
  std::optional<ImageF32> vignette;
  std::string vignette_file;
  std::optional<ExposureList> exposures;
  // calibration.json's response.observed_levels (the levels the fit's samples covered), when
  // the folder is a calibration that says; -1 otherwise.
  int observed_lo = -1;
  int observed_hi = -1;
  double observed_radius = -1.0;  // calibration.json's vignette.observed_radius, or -1
};

// A sequence folder as truth: pcalib.txt, vignette.png, times.txt (exposures when it has a
// third column). Missing files are left empty; a file that is there but bad is an Input error.
Result<PhotometricFolder> loadPhotometricTruth(const std::string& dir);
// A run's calibration folder: pcalib.txt, vignette.png, exposures.txt, each optional, at least
// one present (else an Input error); calibration.json, optional, for the observed levels and
// radius (bad JSON there is an Input error too).
Result<PhotometricFolder> loadPhotometricEstimate(const std::string& dir);

}  // namespace lumaslam::eval
