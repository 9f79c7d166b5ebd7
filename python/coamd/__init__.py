"""coamd: text-to-motion generation and action recognition, over the C API (include/coamd/coamd.h).

Motions are numpy float32 arrays of shape (frames, 22, 3): joint positions in metres, Y up,
SMPL-22 joint order, 20 frames a second. Errors of the library raise coamd.Error with its status
and message.

    import coamd
    model = coamd.Model()                       # the default model; Model(path="bundle/") for another
    walk, = model.generate(["a person walks forward"], seconds=4, seed=1)
    coamd.save(walk, "walk.gif", caption="a person walks forward")
    print(model.recognize(walk, top=3))         # [(label, cosine), ...]

The shared library is found from COAMD_LIBRARY, else next to this package, else in a build tree
of the checkout (build/), else by the dynamic linker (an installed libcoamd.so.0). Install the
package with `python3 -m pip install ./python` (python/pyproject.toml).
"""

import ctypes
import ctypes.util
import os

import numpy as np

__all__ = ["Error", "Model", "devices", "version", "has_default_model", "load", "save", "JOINTS", "FPS", "MAX_FRAMES"]

JOINTS = 22
FPS = 20
MAX_FRAMES = 196

_EDIT_MODES = {"inpaint": 0, "outpaint": 1, "prefix": 2, "suffix": 3}
_EDIT_RANGES = 4
_STREAMS = {"fused": 0, "joint": 1, "bone": 2, "motion": 3}
_ODES = {"euler": 0, "heun": 1}
_WEIGHTS = {"jbm": 0, "j": 1}


class Error(Exception):
    """A failed call of the library: .status (the coamd_status number), .status_name, .message."""

    def __init__(self, status, status_name, message):
        super().__init__(f"{status_name}: {message}" if message else status_name)
        self.status = status
        self.status_name = status_name
        self.message = message


def _candidates():
    env = os.environ.get("COAMD_LIBRARY")
    if env:
        yield env
        return
    here = os.path.dirname(os.path.abspath(__file__))
    yield os.path.join(here, "libcoamd.so")
    root = os.path.dirname(os.path.dirname(here))
    for build in ("build", "build/tests"):
        yield os.path.join(root, build, "libcoamd.so")
    # Installed by `cmake --install`: the dynamic linker's own search (LD_LIBRARY_PATH, ld.so.cache)
    # by soname, which is what a program linked against it would load.
    yield "libcoamd.so.0"
    found = ctypes.util.find_library("coamd")
    if found:
        yield found


def _load_library():
    tried = []
    for path in _candidates():
        if os.path.sep in path and not os.path.exists(path):
            tried.append(path)
            continue
        try:
            return ctypes.CDLL(path)
        except OSError as e:
            tried.append(f"{path} ({e})")
    raise ImportError("coamd: the shared library libcoamd.so was not found; set COAMD_LIBRARY. Tried: "
                      + ", ".join(tried))


class _Options(ctypes.Structure):
    _fields_ = [("seed", ctypes.c_uint), ("steps", ctypes.c_int), ("ode_steps", ctypes.c_int),
                ("ode", ctypes.c_int), ("cfg_scale", ctypes.c_float), ("guidance", ctypes.c_int),
                ("gamma", ctypes.c_float), ("weights", ctypes.c_int), ("guidance_once", ctypes.c_int),
                ("cleanup", ctypes.c_int)]


_lib = _load_library()
_P = ctypes.c_void_p
_INT_P = ctypes.POINTER(ctypes.c_int)
_FLOAT_P = ctypes.POINTER(ctypes.c_float)
_STR_P = ctypes.POINTER(ctypes.c_char_p)
_SIZE_P = ctypes.POINTER(ctypes.c_size_t)
for _name, _args in {
    "coamd_device_count": [_INT_P],
    "coamd_device_describe": [ctypes.c_int, ctypes.c_char_p, ctypes.c_size_t, _SIZE_P],
    "coamd_context_init": [ctypes.c_char_p, ctypes.POINTER(_P)],
    "coamd_context_device_name": [_P, ctypes.c_char_p, ctypes.c_size_t, _SIZE_P],
    "coamd_has_default_model": [_INT_P],
    "coamd_model_init": [_P, ctypes.c_char_p, ctypes.POINTER(_P)],
    "coamd_model_init_files": [_P, ctypes.c_char_p, ctypes.c_char_p, ctypes.c_char_p, ctypes.POINTER(_P)],
    "coamd_model_has_length_predictor": [_P, _INT_P],
    "coamd_model_embedding_size": [_P, _INT_P],
    "coamd_model_class_count": [_P, _INT_P],
    "coamd_model_class_name": [_P, ctypes.c_int, ctypes.c_char_p, ctypes.c_size_t, _SIZE_P],
    "coamd_motion_init": [_FLOAT_P, ctypes.c_int, ctypes.c_int, ctypes.POINTER(_P)],
    "coamd_motion_read": [ctypes.c_char_p, ctypes.c_char_p, ctypes.POINTER(_P)],
    "coamd_motion_frames": [_P, _INT_P],
    "coamd_motion_copy": [_P, _FLOAT_P, ctypes.c_size_t, _SIZE_P],
    "coamd_motion_write_npy": [_P, ctypes.c_char_p],
    "coamd_motion_write_bvh": [_P, ctypes.c_char_p],
    "coamd_motion_write_gif": [_P, ctypes.c_char_p, ctypes.c_char_p],
    "coamd_model_generate": [_P, _STR_P, _INT_P, ctypes.c_int, ctypes.POINTER(_Options), ctypes.POINTER(_P)],
    "coamd_model_edit": [_P, _P, ctypes.c_char_p, ctypes.c_int, ctypes.c_char_p, ctypes.POINTER(_Options),
                         ctypes.POINTER(_P)],
    "coamd_model_recognize": [_P, _P, _STR_P, ctypes.c_int, ctypes.c_int, _INT_P, _FLOAT_P, _INT_P],
    "coamd_model_retrieve": [_P, ctypes.c_char_p, ctypes.POINTER(_P), ctypes.c_int, ctypes.c_int, _INT_P, _FLOAT_P,
                             _INT_P],
    "coamd_model_embed_texts": [_P, _STR_P, ctypes.c_int, _FLOAT_P, ctypes.c_size_t],
    "coamd_model_embed_motions": [_P, ctypes.POINTER(_P), ctypes.c_int, ctypes.c_int, _FLOAT_P, ctypes.c_size_t],
}.items():
    getattr(_lib, _name).argtypes = _args
    getattr(_lib, _name).restype = ctypes.c_int
for _name in ("coamd_context_free", "coamd_model_free", "coamd_motion_free"):
    getattr(_lib, _name).argtypes = [_P]
    getattr(_lib, _name).restype = None
for _name in ("coamd_last_error", "coamd_version"):
    getattr(_lib, _name).argtypes = []
    getattr(_lib, _name).restype = ctypes.c_char_p
_lib.coamd_status_name.argtypes = [ctypes.c_int]
_lib.coamd_status_name.restype = ctypes.c_char_p
_lib.coamd_generate_options_default.argtypes = []
_lib.coamd_generate_options_default.restype = _Options


def _check(status):
    if status != 0:
        raise Error(status, _lib.coamd_status_name(status).decode(), _lib.coamd_last_error().decode())


def _text(s, what):
    if not isinstance(s, str):
        raise TypeError(f"{what} must be a str, got {type(s).__name__}")
    return s.encode()


def _texts(texts, what):
    if isinstance(texts, str):
        texts = [texts]
    encoded = [_text(t, what) for t in texts]
    return (ctypes.c_char_p * max(len(encoded), 1))(*encoded), len(encoded)


def _string(call, *args):
    needed = ctypes.c_size_t(0)
    _check(call(*args, None, 0, ctypes.byref(needed)))
    buf = ctypes.create_string_buffer(needed.value)
    _check(call(*args, buf, needed.value, None))
    return buf.value.decode()


def version():
    return _lib.coamd_version().decode()


def devices():
    """Descriptions of the OpenCL devices, in the order `device=` indexes them."""
    count = ctypes.c_int(0)
    _check(_lib.coamd_device_count(ctypes.byref(count)))
    return [_string(_lib.coamd_device_describe, i).strip() for i in range(count.value)]


def has_default_model():
    has = ctypes.c_int(0)
    _check(_lib.coamd_has_default_model(ctypes.byref(has)))
    return bool(has.value)


class _Motion:
    """A coamd_motion handle owned by Python, freed on exit."""

    def __init__(self, handle):
        self.handle = handle

    @classmethod
    def of(cls, motion):
        a = np.asarray(motion, dtype=np.float32)
        if a.ndim == 2 and a.shape[1] % 3 == 0:
            a = a.reshape(a.shape[0], -1, 3)
        if a.ndim != 3 or a.shape[2] != 3:
            raise ValueError(f"a motion is an array of shape (frames, {JOINTS}, 3), got {a.shape}")
        a = np.ascontiguousarray(a)
        handle = _P()
        _check(_lib.coamd_motion_init(a.ctypes.data_as(_FLOAT_P), a.shape[0], a.shape[1], ctypes.byref(handle)))
        return cls(handle)

    def array(self):
        frames = ctypes.c_int(0)
        _check(_lib.coamd_motion_frames(self.handle, ctypes.byref(frames)))
        out = np.empty((frames.value, JOINTS, 3), dtype=np.float32)
        _check(_lib.coamd_motion_copy(self.handle, out.ctypes.data_as(_FLOAT_P), out.size, None))
        return out

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        _lib.coamd_motion_free(self.handle)
        self.handle = None


def load(path, joint_map=None):
    """A motion from a .npy (T, 22, 3) in metres or a .bvh (joint_map: the rig's map file)."""
    handle = _P()
    _check(_lib.coamd_motion_read(_text(os.fspath(path), "path"),
                                  None if joint_map is None else _text(os.fspath(joint_map), "joint_map"),
                                  ctypes.byref(handle)))
    with _Motion(handle) as m:
        return m.array()


def save(motion, path, caption=None):
    """Writes a motion atomically as .npy, .bvh or an animated stick-figure .gif (by extension)."""
    path = os.fspath(path)
    ext = os.path.splitext(path)[1].lower()
    if ext not in (".npy", ".bvh", ".gif"):
        raise ValueError(f"save: '{path}' is not a .npy, .bvh or .gif path")
    with _Motion.of(motion) as m:
        p = _text(path, "path")
        if ext == ".npy":
            _check(_lib.coamd_motion_write_npy(m.handle, p))
        elif ext == ".bvh":
            _check(_lib.coamd_motion_write_bvh(m.handle, p))
        else:
            _check(_lib.coamd_motion_write_gif(m.handle, p, None if caption is None else _text(caption, "caption")))


def _with_motions(motions, call):
    """call(array of motion handles, count) over one motion or a list of them, freeing the handles after."""
    if isinstance(motions, np.ndarray) and motions.ndim in (2, 3) and motions.dtype != object:
        motions = [motions]
    handles = [_Motion.of(m) for m in motions]
    try:
        return call((_P * max(len(handles), 1))(*[h.handle for h in handles]), len(handles))
    finally:
        for h in handles:
            h.__exit__()


class Model:
    """A model bundle on its own device context: `path` a bundle directory (coamd bundle), or the
    three files ae / recognizer / generator (None: that part of the default model); nothing: the
    default model. `device`: an index or part of a device name (None: COAMD_DEVICE, else the first
    GPU, else the first device). One Model is safe from any thread (its calls run one at a time);
    for parallel work make one per thread."""

    def __init__(self, device=None, path=None, ae=None, recognizer=None, generator=None):
        self._ctx = _P()
        self._model = _P()
        enc = lambda p, what: None if p is None else _text(os.fspath(p), what)
        _check(_lib.coamd_context_init(enc(device if device is None else str(device), "device"),
                                       ctypes.byref(self._ctx)))
        try:
            if path is not None and (ae or recognizer or generator):
                raise ValueError("Model: give path or the files, not both")
            if path is not None or not (ae or recognizer or generator):
                _check(_lib.coamd_model_init(self._ctx, enc(path, "path"), ctypes.byref(self._model)))
            else:
                _check(_lib.coamd_model_init_files(self._ctx, enc(ae, "ae"), enc(recognizer, "recognizer"),
                                                   enc(generator, "generator"), ctypes.byref(self._model)))
        except BaseException:
            self.close()
            raise

    def close(self):
        if getattr(self, "_model", None):
            _lib.coamd_model_free(self._model)
        if getattr(self, "_ctx", None):
            _lib.coamd_context_free(self._ctx)
        self._model = self._ctx = None

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()

    def __del__(self):
        try:
            self.close()
        except Exception:  # at interpreter exit the library may already be unloaded
            pass

    def _handle(self):
        if not self._model:
            raise ValueError("coamd.Model: used after close()")
        return self._model

    def _int(self, call):
        v = ctypes.c_int(0)
        _check(call(self._handle(), ctypes.byref(v)))
        return v.value

    @property
    def device(self):
        return _string(_lib.coamd_context_device_name, self._ctx)

    @property
    def classes(self):
        """The recognizer's training classes: recognize's default labels."""
        return [_string(_lib.coamd_model_class_name, self._handle(), i)
                for i in range(self._int(_lib.coamd_model_class_count))]

    @property
    def embedding_size(self):
        return self._int(_lib.coamd_model_embedding_size)

    @property
    def has_length_predictor(self):
        return bool(self._int(_lib.coamd_model_has_length_predictor))

    @staticmethod
    def _options(seed, cfg, guidance, gamma, steps, ode_steps, ode, weights, guidance_once, raw):
        o = _lib.coamd_generate_options_default()
        if not 0 <= int(seed) < 2 ** 32:
            raise ValueError(f"seed must be 0 to 2**32 - 1, got {seed}")
        o.seed = int(seed)
        for field, value in (("steps", steps), ("ode_steps", ode_steps), ("cfg_scale", cfg), ("gamma", gamma)):
            if value is not None:
                setattr(o, field, value)
        if guidance is not None:
            o.guidance = 1 if guidance else 0
        if guidance_once is not None:
            o.guidance_once = 1 if guidance_once else 0
        o.cleanup = 0 if raw else 1
        if ode is not None:
            if ode not in _ODES:
                raise ValueError(f"ode must be one of {sorted(_ODES)}, got {ode!r}")
            o.ode = _ODES[ode]
        if weights is not None:
            if weights not in _WEIGHTS:
                raise ValueError(f"weights must be one of {sorted(_WEIGHTS)}, got {weights!r}")
            o.weights = _WEIGHTS[weights]
        return o

    def generate(self, texts, seconds=None, frames=None, seed=0, cfg=None, guidance=None, gamma=None, steps=None,
                 ode_steps=None, ode=None, weights=None, guidance_once=None, raw=False):
        """Motions for texts (a str or a list): a list of (frames, 22, 3) arrays. The length of each,
        in seconds or frames (one for all or one per text; 4 to 196 frames, rounded down to a
        multiple of 4), or None (for all or in the list): the model's length predictor draws it. The same seed gives the
        same motions. Options left None keep `coamd generate`'s defaults (cfg: the model's own, guidance on,
        gamma 1, steps 12, ode_steps 16, ode "heun", weights "jbm"). The bones have fixed lengths and planted
        feet are pinned, as `coamd generate` writes them; raw=True: the network's own joints."""
        arr, count = _texts(texts, "a text")
        if seconds is not None and frames is not None:
            raise ValueError("generate: give seconds or frames, not both")
        lengths = [0] * count
        given = frames if frames is not None else seconds
        if given is not None:
            per = list(given) if np.ndim(given) else [given] * count
            if len(per) != count:
                raise ValueError(f"generate: {len(per)} lengths for {count} texts")
            # None: that text's length from the predictor (0 to the library).
            lengths = [0 if v is None else int(v) if frames is not None else int(np.floor(float(v) * FPS + 1e-9))
                       for v in per]
            if any(v <= 0 for v, g in zip(lengths, per) if g is not None):
                raise ValueError(f"generate: lengths must be positive, got {per}")
        o = self._options(seed, cfg, guidance, gamma, steps, ode_steps, ode, weights, guidance_once, raw)
        out = (_P * count)()
        _check(_lib.coamd_model_generate(self._handle(), arr, (ctypes.c_int * count)(*lengths), count,
                                         ctypes.byref(o), out))
        motions = []
        for handle in out:
            with _Motion(_P(handle)) as m:
                motions.append(m.array())
        return motions

    def edit(self, motion, text, mode=None, ranges=None, seed=0, cfg=None, guidance=None, gamma=None, steps=None,
             ode_steps=None, ode=None, weights=None, guidance_once=None, raw=False):
        """The motion with part regenerated from text: mode "inpaint", "outpaint", "prefix" or
        "suffix", or ranges of seconds such as "1.5s-3.0s,4s-5s". The kept frames are unchanged; the
        regenerated ones take their bone lengths (raw=True: the network's own joints)."""
        if (mode is None) == (ranges is None):
            raise ValueError("edit: give mode or ranges")
        if mode is not None and mode not in _EDIT_MODES:
            raise ValueError(f"edit: mode must be one of {sorted(_EDIT_MODES)}, got {mode!r}")
        o = self._options(seed, cfg, guidance, gamma, steps, ode_steps, ode, weights, guidance_once, raw)
        out = _P()
        with _Motion.of(motion) as m:
            _check(_lib.coamd_model_edit(self._handle(), m.handle, _text(text, "text"),
                                         _EDIT_RANGES if mode is None else _EDIT_MODES[mode],
                                         None if ranges is None else _text(ranges, "ranges"), ctypes.byref(o),
                                         ctypes.byref(out)))
        with _Motion(out) as edited:
            return edited.array()

    def recognize(self, motion, labels=None, top=5):
        """The top labels (default: the model's classes) for a motion, best first: [(label, cosine)]."""
        names = self.classes if labels is None else [labels] if isinstance(labels, str) else list(labels)
        arr, count = (None, 0) if labels is None else _texts(names, "a label")
        top = int(top)
        indices = (ctypes.c_int * max(top, 1))()
        scores = (ctypes.c_float * max(top, 1))()
        found = ctypes.c_int(0)
        with _Motion.of(motion) as m:
            _check(_lib.coamd_model_recognize(self._handle(), m.handle, arr, count, top, indices, scores,
                                              ctypes.byref(found)))
        return [(names[indices[i]], float(scores[i])) for i in range(found.value)]

    def embed_text(self, texts):
        """Unit-length text embeddings, (N, E) float32 (one row for a str)."""
        arr, count = _texts(texts, "a text")
        out = np.empty((count, self.embedding_size), dtype=np.float32)
        _check(_lib.coamd_model_embed_texts(self._handle(), arr, count, out.ctypes.data_as(_FLOAT_P), out.size))
        return out

    def embed_motion(self, motions, stream="fused"):
        """Unit-length motion embeddings, (N, E) float32: a motion or a list of them; stream
        "fused" (what recognition uses), "joint", "bone" or "motion"."""
        if stream not in _STREAMS:
            raise ValueError(f"embed_motion: stream must be one of {sorted(_STREAMS)}, got {stream!r}")
        def embed(arr, count):
            out = np.empty((count, self.embedding_size), dtype=np.float32)
            _check(_lib.coamd_model_embed_motions(self._handle(), arr, count, _STREAMS[stream],
                                                  out.ctypes.data_as(_FLOAT_P), out.size))
            return out
        return _with_motions(motions, embed)

    def retrieve(self, text, motions, top=5):
        """The top of `motions` (a list) most similar to the text, best first: [(index, cosine)]."""
        top = int(top)
        indices = (ctypes.c_int * max(top, 1))()
        scores = (ctypes.c_float * max(top, 1))()
        found = ctypes.c_int(0)

        def retrieve(arr, count):
            _check(_lib.coamd_model_retrieve(self._handle(), _text(text, "text"), arr, count, top, indices, scores,
                                             ctypes.byref(found)))
            return [(indices[i], float(scores[i])) for i in range(found.value)]
        return _with_motions(motions, retrieve)
