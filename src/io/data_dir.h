#pragma once
// Where optional reference data (the EMoR response model, emor/{emor,invemor}.txt) is looked
// for: the configured folder, else $LUMASLAM_DATA_DIR, else the checkout's ../shared/data
// (compiled in). An installed binary usually has none of them; callers fall back to built-in
// models and say so.
//
// Thread-safety: reads the environment; call at start-up, before threads exist.

#include <string>

namespace lumaslam::io {

std::string sharedDataDir(const std::string& configured = {});

}  // namespace lumaslam::io
