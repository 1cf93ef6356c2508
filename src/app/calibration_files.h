#pragma once
// Glue between the app and the inline calibration (docs/CALIBRATION.md):
//   - InlineCalibrationConfig and the response basis from the app config;
//   - the calibration folder, in the formats DSO users already read (its gamma=/vignette=
//     inputs): pcalib.txt (256 values of g), vignette.png (16-bit, input resolution),
//     exposures.txt (id t_s exposure_ms_estimated exposure_ms_metadata; "nan" when the metadata
//     is unknown), calibration.json (model, coefficients, validation, frames used) and, for
//     `lumaslam calibrate`, report.svg (curves for a person to check);
//   - reading a saved folder back (the service's state directory) to start from it.
// Every file is written atomically (temp + rename): a crash never leaves a torn calibration.
//
// Thread-safety: free functions, reentrant (distinct folders).

#include <nlohmann/json.hpp>
#include <optional>
#include <span>
#include <string>
#include <vector>

#include "app/config.h"
#include "core/error.h"
#include "eval/inputs.h"
#include "photometric/online_calibrator.h"
#include "pipeline/inline_calibration.h"

namespace lumaslam::app {

pipeline::InlineCalibrationConfig inlineCalibrationConfig(const AppConfig& cfg, int width,
                                                          int height, bool synchronous);

// The EMoR inverse basis (emor/invemor.txt under io::sharedDataDir()) when the config's model is
// emor or auto; nullopt for quadratic or when auto finds no file (logged). Fails when the model
// is emor and the file is missing or bad.
Result<std::optional<photometric::InvEmorModel>> responseBasis(const AppConfig& cfg);

// calibration.json content for the calibrator's current state.
nlohmann::json calibrationJson(const photometric::OnlineCalibrator& cal, int width, int height);

// Writes pcalib.txt, vignette.png, exposures.txt (from `exposures`, e.g. cal.exposures()) and
// calibration.json (calibrationJson + extra's keys) into dir (created).
Result<void> writeCalibrationFolder(const std::string& dir,
                                    const photometric::OnlineCalibrator& cal,
                                    std::span<const photometric::ExposureRecord> exposures,
                                    int width, int height, const nlohmann::json& extra = {});

// Exposure per frame in ms from the chained ratio estimates, anchored to the metadata by the
// one global scale that cannot be observed (see the .cpp).
std::vector<double> estimatedExposuresMs(std::span<const photometric::ExposureRecord> rec);

// A saved, validated calibration for width x height frames; nullopt when the folder has none or
// it was made for another frame size (logged). Input error when it is there but broken.
Result<std::optional<photometric::CalibrationModel>> readSavedCalibration(const std::string& dir,
                                                                          int width, int height);

// report.svg: response curve, vignette (image and radial profile), exposure trace; the truth
// overlaid when given.
std::string renderCalibrationReport(const photometric::OnlineCalibrator& cal,
                                    std::span<const photometric::ExposureRecord> exposures,
                                    int width, int height, const eval::PhotometricFolder* truth);

}  // namespace lumaslam::app
