// `rigctl synth --count N --out DIR [options]`: synthetic rigged characters
// (core/synth/humanoid.h), one file per seed S, S+1, …, named <seed>.npz / <seed>.glb,
// plus DIR/manifest.json (seed, vertices, faces, posed, stylized, clothing, ms).
//
//   --seed S                 first seed (default 1)
//   --format npz|glb|both    competition npz (default), rigged GLB (VRM joint names), or both
//   --deflate                deflate the npz members
//   --rest random|t|a        rest pose (default random)
//   --pose-probability P     chance of a random pose (default 0)
//   --pose-angle DEG         range of a random pose (default 30)
//   --cells N                grid cells along the height (default random 95–140)
//   --no-clothing            bare bodies
// Prints generation speed: median ms per character and characters per second (generation
// only, and with writing).  Exit status: 0 written, 1 a write failed, 2 a bad command line.
#pragma once

#include "client/uint_option.h"  // parse_uint_option, used with the synth options

#include "core/synth/humanoid.h"

#include <cstddef>
#include <cstdint>
#include <string>
#include <vector>

namespace autorig::client {

// Consumes the synth option at args[*i] (and its value) into `options`; false if args[*i]
// is not a generator option.  Throws std::invalid_argument on a bad value.
bool parse_synth_option(const std::vector<std::string>& args, std::size_t* i, synth::SynthOptions* options);

int run_synth(const std::vector<std::string>& args);

}  // namespace autorig::client
