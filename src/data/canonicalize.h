// HumanML3D-style canonical frame (model-spec §1.1) and left/right mirroring.
// Canonical: the lowest joint over the whole clip at y = 0, the root's XZ at frame 0 at the origin,
// and frame 0 facing +Z, where facing = normalise(cross(up, across)) with
// across = (r_hip - l_hip) + (r_shoulder - l_shoulder) projected on XZ. With that sign the
// subject's left is +X, as in HumanML3D's files.
#pragma once

#include <array>
#include <string>

#include "data/motion.h"
#include "data/skeleton.h"

namespace coamd::data {

// Shifts the clip vertically so its lowest joint over all frames is at y = 0.
void put_on_floor(Motion& motion);

// The unit facing direction (x, z) of frame t. Status::numeric_error when the hips and shoulders
// give no horizontal direction (e.g. all joints on one vertical line).
std::array<double, 2> facing_xz(const Motion& motion, int t, const Skeleton& skeleton);

// Floor, root XZ of frame 0 to the origin, rotation about Y so frame 0 faces +Z (in double).
void canonicalize(Motion& motion, const Skeleton& skeleton);

// Left/right mirror: negate x and swap each joint with its mirror partner.
void mirror(Motion& motion, const Skeleton& skeleton);

// Swaps the sides a caption names: left <-> right (also leftward(s) <-> rightward(s)) and
// clockwise <-> counterclockwise (counter-clockwise, anticlockwise, anti-clockwise), whole words
// only, keeping capitalisation. Works on raw captions and on "word/POS" token strings.
std::string mirror_caption(const std::string& caption);

}  // namespace coamd::data
