#pragma once
// Error textures (the paper's error-texture mapping): per face a block of texels, one per
// raster sample, packed into PNG atlas pages with the mesh and its UVs (docs/formats.md,
// "Error textures").

#include <string>

#include "metro/answers/colorize.h"
#include "metro/run/run_file.h"

namespace metro::detail {

// Atlas pages are kPage x kPage texels; a face's block is at most kMaxBlock texels high
// (taller or wider faces are downsampled by a whole factor).
constexpr int kPage = 4096;
constexpr int kMaxBlock = 510;

void write_texture(const RunFile& run, const RunSummary& sum, const ColorizeOptions& o, const std::string& mesh,
                   double top, const Control& ctl);

}  // namespace metro::detail
