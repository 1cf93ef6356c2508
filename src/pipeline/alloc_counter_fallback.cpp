// Weak defaults for the allocation counter API (see alloc_counter.h): an executable that does
// not link lumaslam_alloc_counter gets "unavailable" instead of a link error.
#include "pipeline/alloc_counter.h"

namespace lumaslam::alloc {

__attribute__((weak)) bool available() {
  return false;
}
__attribute__((weak)) std::uint64_t threadCount() {
  return 0;
}
__attribute__((weak)) std::uint64_t totalCount() {
  return 0;
}

}  // namespace lumaslam::alloc
