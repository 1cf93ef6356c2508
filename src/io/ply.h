#pragma once
// Point clouds as binary little-endian PLY (the map output, map.ply). Header as written:
//
//   ply
//   format binary_little_endian 1.0
//   comment lumaslam map
//   element vertex <N>
//   property float x
//   property float y
//   property float z
//   property float nx          \  only if normals are given
//   property float ny           |
//   property float nz          /
//   property uchar intensity
//   property uchar red         \  only if colours are given
//   property uchar green        |
//   property uchar blue        /
//   end_header
//
// followed by N records of those properties, packed, in that order. MeshLab, CloudCompare and
// Open3D read it. The reader is deliberately tiny: it reads binary little-endian vertex elements
// with float/uchar properties in any order (what this writer and most tools emit), nothing else.
//
// Thread-safety: free functions, reentrant.

#include <array>
#include <cstdint>
#include <string>
#include <vector>

#include <Eigen/Core>

#include "core/error.h"

namespace lumaslam::io {

struct PointCloud {
  std::vector<Eigen::Vector3f> positions;            // world frame
  std::vector<std::uint8_t> intensities;             // same size as positions
  std::vector<Eigen::Vector3f> normals;              // empty, or same size as positions
  std::vector<std::array<std::uint8_t, 3>> colours;  // empty, or same size (RGB)
};

// Atomic. Rejects mismatched array sizes (Internal error).
Result<void> writePly(const std::string& path, const PointCloud& cloud);
// Missing intensity reads as 0. Errors name the file and the header line or vertex.
Result<PointCloud> readPly(const std::string& path);

}  // namespace lumaslam::io
