// The bone and motion streams of a padded batch of poses x [batch, frames, joints*3]
// (model-spec §1.5): bone[t,j] = x[t,j] - x[t,ref(j)], motion[t] = x[t] - x[t-1] for
// 1 <= t < length, both zero at t >= length (padding); motion[0] = 0. One work-item per frame
// (a contiguous row of joints*3 floats): the motion runs over the row in float16 blocks, the bones
// joint by joint as float3. One element per work-item needed a division per element and a search
// over the joints in the backward, which PoCL left scalar.
#include "block16.clh"

// This work-item's row and its frame's padding state; false past the last row.
inline bool stream_row(const int batch, const int frames, __global const int* lengths, int* row,
                       int* t, int* length) {
  *row = get_global_id(0);
  if (*row >= batch * frames) return false;
  *t = *row % frames;
  *length = lengths[*row / frames];
  return true;
}

__kernel void streams_forward(TENSOR(bone), TENSOR(motion), TENSOR(x), ITENSOR(lengths),
                              ITENSOR(bone_ref), const int batch, const int frames,
                              const int joints) {
  BIND(bone); BIND(motion); BIND(x); BIND_INT(lengths); BIND_INT(bone_ref);
  const int width = joints * 3;
  int row, t, length;
  if (!stream_row(batch, frames, lengths, &row, &t, &length)) return;
  const bool valid = t < length, moving = valid && t > 0;
  __global const float* xr = x + row * width;
  for (int c = 0; c < width; c += 16) {
    const int w = min(16, width - c);
    store16(moving ? load16(xr + c, w) - load16(xr + c - width, w) : (float16)(0.0f),
            motion + row * width + c, w);
  }
  __global float* br = bone + row * width;
  for (int j = 0; j < joints; ++j)
    vstore3(valid ? vload3(j, xr) - vload3(bone_ref[j], xr) : (float3)(0.0f), j, br);
}

// d_x += the transpose of both maps. One work-item owns a row of d_x, so the bones scatter into
// it without atomics: joint j receives its bone's gradient and gives it back to ref(j) (a root,
// ref(j) = j, has no bone); the motion gradient of frame t arrives with + at t and - at t - 1.
// use_bone / use_motion = 0 skip a stream.
__kernel void streams_backward(TENSOR(d_x), TENSOR(d_bone), TENSOR(d_motion), ITENSOR(lengths),
                               ITENSOR(bone_ref), const int batch, const int frames,
                               const int joints, const int use_bone, const int use_motion) {
  BIND(d_x); BIND(d_bone); BIND(d_motion); BIND_INT(lengths); BIND_INT(bone_ref);
  const int width = joints * 3;
  int row, t, length;
  if (!stream_row(batch, frames, lengths, &row, &t, &length) || t >= length) return;
  __global float* dx = d_x + row * width;
  if (use_motion) {
    const bool here = t > 0, next = t + 1 < length;  // the next frame may not exist
    __global const float* dm = d_motion + row * width;
    for (int c = 0; c < width; c += 16) {
      const int w = min(16, width - c);
      const float16 own = here ? load16(dm + c, w) : (float16)(0.0f);
      const float16 later = next ? load16(dm + c + width, w) : (float16)(0.0f);
      store16(load16(dx + c, w) + own - later, dx + c, w);
    }
  }
  if (use_bone) {
    __global const float* db = d_bone + row * width;
    for (int j = 0; j < joints; ++j) {
      const int r = bone_ref[j];
      if (r == j) continue;
      const float3 g = vload3(j, db);
      vstore3(vload3(j, dx) + g, j, dx);
      vstore3(vload3(r, dx) - g, r, dx);
    }
  }
}
