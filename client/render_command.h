// `rigctl render (FILE | --synth SEED) --out PNG [options]`: a front and a side picture of a
// character with its 22 joints drawn on top (client/ortho_render.h), so a person can see
// that the joints sit where they should.
//
//   FILE            any file core/mesh/import.h reads, mapped to the 22 joints
//                   (core/rig/map_rig.h); joints not found are drawn hollow (white)
//   --synth SEED    a synthetic character (the generator options of `rigctl synth`)
//   --weights       colour the surface by the skin weights (each joint its own colour)
//   --size H        picture height in pixels (default 900)
//   --repose DEG    first pose the character by its own rig (the competition's random pose
//                   of up to DEG per joint, root upright; --pose-seed N, default 2025): for
//                   a rigged result, how the predicted rig moves the mesh
// Exit status: 0 written, 1 the input could not be read or the PNG written, 2 a bad command line.
#pragma once

#include <string>
#include <vector>

namespace autorig::client {

int run_render(const std::vector<std::string>& args);

}  // namespace autorig::client
