// The bone and motion streams of a padded batch of poses x [batch, frames, joints*3]
// (model-spec §1.5): bone[t,j] = x[t,j] - x[t,ref(j)], motion[t] = x[t] - x[t-1] for
// 1 <= t < length, both zero at t >= length (padding); motion[0] = 0. One work-item per element.

__kernel void streams_forward(TENSOR(bone), TENSOR(motion), TENSOR(x), ITENSOR(lengths),
                              ITENSOR(bone_ref), const int batch, const int frames,
                              const int joints) {
  BIND(bone); BIND(motion); BIND(x); BIND_INT(lengths); BIND_INT(bone_ref);
  const int width = joints * 3;
  const int i = get_global_id(0);
  if (i >= batch * frames * width) return;
  const int row = i / width, e = i - row * width;
  const int t = row % frames, b = row / frames;
  const bool valid = t < lengths[b];
  bone[i] = valid ? x[i] - x[row * width + bone_ref[e / 3] * 3 + e % 3] : 0.0f;
  motion[i] = valid && t > 0 ? x[i] - x[i - width] : 0.0f;
}

// d_x += the transpose of both maps (each gathered per element, so no atomics): a joint receives
// its own bone's gradient, minus that of every bone referring to it, plus the motion gradient of
// its frame, minus that of the next frame. use_bone / use_motion = 0 skip a stream.
__kernel void streams_backward(TENSOR(d_x), TENSOR(d_bone), TENSOR(d_motion), ITENSOR(lengths),
                               ITENSOR(bone_ref), const int batch, const int frames,
                               const int joints, const int use_bone, const int use_motion) {
  BIND(d_x); BIND(d_bone); BIND(d_motion); BIND_INT(lengths); BIND_INT(bone_ref);
  const int width = joints * 3;
  const int i = get_global_id(0);
  if (i >= batch * frames * width) return;
  const int row = i / width, e = i - row * width;
  const int t = row % frames, b = row / frames;
  const int j = e / 3, c = e % 3;
  const int length = lengths[b];
  if (t >= length) return;
  float acc = 0.0f;
  if (use_bone) {
    if (bone_ref[j] != j) acc += d_bone[i];
    for (int k = 0; k < joints; ++k)
      if (k != j && bone_ref[k] == j) acc -= d_bone[row * width + k * 3 + c];
  }
  if (use_motion) {
    if (t > 0) acc += d_motion[i];
    if (t + 1 < length) acc -= d_motion[i + width];
  }
  d_x[i] += acc;
}
