#pragma once
// A short simulated sequence rectified with the true photometric calibration (what
// `--photometric file` gives the direct part), with its pyramids, gradient pyramids, true poses
// and true inverse depths, for the direct-part unit tests. Noise stays on; motion blur and the
// rolling shutter can be turned off (`clean`) to test the alignment against an exact model.
#include <cstdint>
#include <memory>
#include <string>
#include <vector>

#include "core/pyramid.h"
#include "photometric/correction.h"
#include "sim/simulator.h"
#include "slam/direct/direct_tracker.h"
#include "slam/direct/gradient_pyramid.h"
#include "slam/direct/pinhole.h"
#include "slam/direct/pixel_selector.h"

namespace lumaslam::direct::testing {

class SimFrames {
 public:
  SimFrames(const std::string& preset, std::uint64_t seed, int frames, int width, bool clean = true,
            int levels = 5, bool normalise_exposure = true) {
    auto cfg = sim::presetConfig(preset, seed);
    if (!cfg) {
      return;
    }
    // The path is a closed loop over the preset's length; render only its first frames.
    cfg->width = width;
    cfg->height = width * 3 / 4;
    cfg->data_dir = LUMASLAM_SHARED_DATA_DIR;
    if (clean) {
      cfg->render.motion_blur = false;
      cfg->render.line_time_s = 0.0;
    }
    sim::finalizeConfig(*cfg);
    auto s = sim::Simulator::create(*cfg);
    if (!s) {
      return;
    }
    sim_ = std::move(*s);
    const int w = cfg->width;
    const int h = cfg->height;
    const auto& k = sim_->intrinsics();
    camera_ = {k.fx, k.fy, k.cx, k.cy};
    photometric::CorrectionTables& tables = tables_;
    tables.reserve(w, h);
    if (!photometric::bake(sim_->response(), &sim_->vignette(), w, h, tables)) {
      return;
    }
    tables.version = 1;
    tables.flags = photometric::CorrectionFromFile;
    ImageU8 raw(w, h);
    ImageF32 rect(w, h);
    double e_ref = 0.0;
    for (int i = 0; i < frames; ++i) {
      const sim::FrameInfo info = sim_->next(raw);
      if (i == 0) {
        e_ref = info.exposure_ms;
      }
      const double scale = normalise_exposure ? e_ref / info.exposure_ms : 1.0;
      photometric::rectify(raw.view(), tables, static_cast<float>(scale), rect.view());
      scales_.push_back(static_cast<float>(scale));
      auto pyr = std::make_unique<PyramidF32>();
      pyr->allocate(w, h, levels);
      pyr->build(rect.view());
      auto gp = std::make_unique<GradientPyramid>();
      gp->allocate(w, h, levels);
      gp->build(*pyr);
      pyramids_.push_back(std::move(pyr));
      auto kept = std::make_unique<ImageU8>(w, h);
      std::copy(raw.data(), raw.data() + raw.pixelCount(), kept->data());
      raws_.push_back(std::move(kept));
      gradients_.push_back(std::move(gp));
      infos_.push_back(info);
    }
    ok_ = true;
  }

  [[nodiscard]] bool ok() const { return ok_; }
  [[nodiscard]] int frames() const { return static_cast<int>(infos_.size()); }
  [[nodiscard]] int width() const { return pyramids_.front()->level(0).width(); }
  [[nodiscard]] int height() const { return pyramids_.front()->level(0).height(); }
  [[nodiscard]] const Pinhole& camera() const { return camera_; }
  [[nodiscard]] ImageView<const float> image(int i) const {
    return pyramids_[static_cast<std::size_t>(i)]->level(0);
  }
  // The 8-bit frame as the camera gave it (what the ORB front end tracks on).
  [[nodiscard]] const ImageU8& raw(int i) const { return *raws_[static_cast<std::size_t>(i)]; }
  // The exposure scale frame i was corrected with (e_ref / e_i, or 1), and the true tables.
  [[nodiscard]] float scale(int i) const { return scales_[static_cast<std::size_t>(i)]; }
  [[nodiscard]] const photometric::CorrectionTables& tables() const { return tables_; }
  [[nodiscard]] const PyramidF32& pyramid(int i) const {
    return *pyramids_[static_cast<std::size_t>(i)];
  }
  [[nodiscard]] const GradientPyramid& gradients(int i) const {
    return *gradients_[static_cast<std::size_t>(i)];
  }
  [[nodiscard]] const sim::FrameInfo& info(int i) const {
    return infos_[static_cast<std::size_t>(i)];
  }
  // True T_j_i (frame i's camera coordinates into frame j's).
  [[nodiscard]] SE3d relative(int j, int i) const {
    return info(j).T_world_cam.inverse() * info(i).T_world_cam;
  }
  // True inverse depth of level-0 pixel (u, v) of frame i.
  [[nodiscard]] double idepth(int i, double u, double v) const {
    const SE3d& T_wc = info(i).T_world_cam;
    const Eigen::Vector3d P = sim_->renderer().pointAt(T_wc, u, v);
    return 1.0 / (T_wc.inverse() * P).z();
  }

 private:
  std::unique_ptr<sim::Simulator> sim_;
  Pinhole camera_;
  std::vector<std::unique_ptr<PyramidF32>> pyramids_;
  std::vector<std::unique_ptr<ImageU8>> raws_;
  std::vector<std::unique_ptr<GradientPyramid>> gradients_;
  std::vector<sim::FrameInfo> infos_;
  std::vector<float> scales_;
  photometric::CorrectionTables tables_;
  bool ok_ = false;
};

// Points of frame `i` selected by the PixelSelector (about `target` of them), at their true
// inverse depths; empty when the selector cannot be configured.
inline std::vector<ReferencePoint> truePoints(const SimFrames& sim, int i, int target) {
  PixelSelector sel;
  SelectorConfig cfg;
  cfg.target = target;
  if (!sel.configure(sim.width(), sim.height(), cfg)) {
    return {};
  }
  std::vector<Candidate> c(static_cast<std::size_t>(2 * target));
  const int n = sel.select(sim.image(i), {}, c);
  std::vector<ReferencePoint> pts;
  pts.reserve(static_cast<std::size_t>(n));
  for (int k = 0; k < n; ++k) {
    const Candidate& p = c[static_cast<std::size_t>(k)];
    pts.push_back(
        {p.x, p.y,
         static_cast<float>(sim.idepth(i, static_cast<double>(p.x), static_cast<double>(p.y)))});
  }
  return pts;
}

}  // namespace lumaslam::direct::testing
