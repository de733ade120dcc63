// svla-keysteps — pictures of one episode's extraction, for a person checking the keysteps:
//  * an SVG of translational and rotational speed (raw and smoothed), the episode's thresholds,
//    the gripper state and the chosen keysteps coloured by type;
//  * a contact sheet (JPEG, TurboJPEG) of the keystep frames when the episode has images.
#pragma once

#include <string>

#include "tools/keysteps/episode.h"
#include "tools/keysteps/extract.h"

namespace svla::tools::keysteps {

Status write_episode_svg(const std::string& path, const std::string& title, const Extractor& extractor,
                         const EpisodeResult& result);

// Decodes each keystep frame (image_jpeg, or image_paths resolved against image_root), scales it to
// `cell` pixels on its longer side, and tiles them left to right with a coloured bar per type.
// Returns kNotFound when the episode has no images.
Status write_contact_sheet(const std::string& path, const Episode& ep, const EpisodeResult& result,
                           const std::string& image_root, int cell = 128);

// The JPEG itself when its longer side is at most max_side; otherwise decoded at the largest
// TurboJPEG DCT scale that fits (or the smallest scale) and re-encoded at `quality`.
Result<std::string> jpeg_fit(const std::string& jpeg, int max_side, int quality = 90);

// RGB of a keystep type in both pictures.
void keystep_colour(KeystepType type, unsigned char rgb[3]);

}  // namespace svla::tools::keysteps
