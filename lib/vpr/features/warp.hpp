// Known image transformations: homographies and photometric changes, for making image pairs with a
// known correspondence (the descriptor tests' matching evaluation and the patch pairs that the
// learned descriptors are trained on, patch_pairs.hpp).
//
// A homography H maps pixel coordinates of a first image to pixel coordinates of a second image
// (OpenCV's convention: origin at the centre of the top-left pixel). warp_image() makes the second
// image with cv::warpPerspective (bilinear, black outside the first image), then an optional
// photometric change (Gaussian blur, then gain and offset, then seeded Gaussian noise, saturated to
// 8 bits).
// Errors: vpr::UsageError (bad arguments), vpr::IoError / vpr::FormatError (read_homography).
#pragma once

#include <cstdint>
#include <string>

#include <opencv2/core.hpp>

namespace vpr::features {

// Applied to the second image after the warp.
struct Photometric {
  double blur_sigma = 0;  // Gaussian blur sigma in pixels (kernel size from sigma); 0 = none
  double gain = 1;        // I' = gain * I + offset, rounded and saturated to 0..255
  double offset = 0;
  double noise_sigma = 0;        // then additive Gaussian noise of this sigma (grey levels); 0 = none
  std::uint64_t noise_seed = 0;  // seed of the noise (cv::RNG): the same seed, the same noise
};

// A synthetic transformation: the second image is warp(first, H) then the photometric change.
struct Transformation {
  std::string name;  // short label for tables, e.g. "rot30", "scale0.7", "blur2"
  cv::Matx33d H = cv::Matx33d::eye();
  Photometric photometric;
};

// Homographies about the centre ((cols - 1) / 2, (rows - 1) / 2) of an image of `size`.
// Positive degrees turn the picture counter-clockwise on screen (as cv::getRotationMatrix2D).
cv::Matx33d rotation_about_centre(cv::Size size, double degrees);
cv::Matx33d scale_about_centre(cv::Size size, double scale);

// The second image of a transformation (same size as `gray`, 8-bit grayscale).
cv::Mat warp_image(const cv::Mat& gray, const Transformation& t);

// H applied to (x, y); false if the point maps to infinity (or behind the camera).
bool project_point(const cv::Matx33d& H, double x, double y, double& px, double& py);
// (x, y) lies inside an image of `size` (pixel centres 0 .. size - 1).
bool inside_image(cv::Size size, double x, double y);

// Reads a 3x3 matrix node from an OpenCV FileStorage file (XML/YAML); throws naming file and node.
cv::Matx33d read_homography(const std::string& path, const std::string& node);

}  // namespace vpr::features
