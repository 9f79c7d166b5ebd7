"""The Python binding on the tiny random bundle the C API tests use (COAMD_TEST_BUNDLE, written by
make_tiny_bundle; ctest sets it and COAMD_LIBRARY): errors as coamd.Error with the library's
status and message, generation by seed, editing, recognition, embeddings, files."""

import os
import tempfile
import unittest

import numpy as np

import coamd

BUNDLE = os.environ.get("COAMD_TEST_BUNDLE", "")
FAST = dict(steps=3, ode_steps=2)


@unittest.skipUnless(os.path.isdir(BUNDLE), "COAMD_TEST_BUNDLE is not a bundle directory (ctest sets it)")
class TinyModel(unittest.TestCase):
    @classmethod
    def setUpClass(cls):
        cls.model = coamd.Model(path=BUNDLE)
        cls.walk, cls.wave = cls.model.generate(["a person walks forward", "someone waves a hand"],
                                                frames=[40, None], seed=3, **FAST)

    @classmethod
    def tearDownClass(cls):
        cls.model.close()

    def test_devices_and_version(self):
        self.assertGreater(len(coamd.devices()), 0)
        self.assertRegex(coamd.version(), r"^\d+\.\d+\.\d+$")
        self.assertTrue(self.model.device)

    def test_model_properties(self):
        self.assertEqual(self.model.classes, ["walk forward", "jump up", "wave a hand"])
        self.assertTrue(self.model.has_length_predictor)
        self.assertGreater(self.model.embedding_size, 0)

    def test_generate_lengths_and_seed(self):
        self.assertEqual(self.walk.shape, (40, 22, 3))
        self.assertEqual(self.walk.dtype, np.float32)
        self.assertTrue(np.isfinite(self.walk).all())
        self.assertEqual(self.wave.shape[0] % 4, 0)
        self.assertTrue(4 <= self.wave.shape[0] <= coamd.MAX_FRAMES)
        again = self.model.generate(["a person walks forward", "someone waves a hand"], frames=[40, None], seed=3,
                                    **FAST)
        np.testing.assert_array_equal(again[0], self.walk)
        np.testing.assert_array_equal(again[1], self.wave)
        other, = self.model.generate("a person walks forward", frames=40, seed=4, **FAST)
        self.assertFalse(np.array_equal(other, self.walk))
        unguided, = self.model.generate("a person walks forward", frames=40, seed=3, guidance=False, **FAST)
        self.assertFalse(np.array_equal(unguided, self.walk))
        two_seconds, = self.model.generate("a person jumps up", seconds=2.1, seed=1, **FAST)
        self.assertEqual(two_seconds.shape, (40, 22, 3))

    def test_generate_fixes_bone_lengths_unless_raw(self):
        parents = [0, 0, 0, 1, 2, 3, 4, 5, 6, 7, 8, 9, 9, 9, 12, 13, 14, 16, 17, 18, 19]  # of joints 1..21

        def bone_variation(m):
            lengths = np.linalg.norm(m[:, 1:] - m[:, parents], axis=2)
            return float((lengths.max(axis=0) - lengths.min(axis=0)).max())

        raw, = self.model.generate("a person walks forward", frames=40, seed=3, raw=True, **FAST)
        self.assertLess(bone_variation(self.walk), 1e-4)
        self.assertGreater(bone_variation(raw), 1e-3)
        np.testing.assert_array_equal(raw[:, 0], self.walk[:, 0])  # the clean-up keeps the pelvis

    def test_edit_keeps_the_given_frames(self):
        edited = self.model.edit(self.walk, "a person jumps up", mode="inpaint", seed=2, **FAST)
        self.assertEqual(edited.shape, self.walk.shape)
        np.testing.assert_array_equal(edited[:8], self.walk[:8])
        np.testing.assert_array_equal(edited[32:], self.walk[32:])
        self.assertFalse(np.array_equal(edited[8:32], self.walk[8:32]))
        ranged = self.model.edit(self.walk, "a person jumps up", ranges="0.5s-1.0s", seed=2, **FAST)
        np.testing.assert_array_equal(ranged[:8], self.walk[:8])
        np.testing.assert_array_equal(ranged[20:], self.walk[20:])

    def test_recognize_scores_are_embedding_cosines(self):
        top = self.model.recognize(self.walk, top=2)
        self.assertEqual(len(top), 2)
        self.assertGreaterEqual(top[0][1], top[1][1])
        motion = self.model.embed_motion(self.walk)
        labels = self.model.embed_text([label for label, _ in top])
        np.testing.assert_allclose(labels @ motion[0], [score for _, score in top], atol=1e-4)
        custom = self.model.recognize(self.walk, labels=["a person jumps up", "a person walks forward"], top=5)
        self.assertEqual(sorted(label for label, _ in custom), ["a person jumps up", "a person walks forward"])

    def test_retrieve_ranks_motions_by_cosine_to_the_text(self):
        found = self.model.retrieve("a person walks forward", [self.walk, self.wave], top=5)
        self.assertEqual(sorted(index for index, _ in found), [0, 1])
        self.assertGreaterEqual(found[0][1], found[1][1])
        text = self.model.embed_text("a person walks forward")[0]
        motions = self.model.embed_motion([self.walk, self.wave])
        np.testing.assert_allclose([motions[i] @ text for i, _ in found], [score for _, score in found], atol=1e-4)
        with self.assertRaises(coamd.Error) as caught:
            self.model.retrieve("a person walks forward", [self.walk, self.walk[:1]])
        self.assertIn("motions[1]", caught.exception.message)

    def test_embeddings_have_unit_rows(self):
        texts = self.model.embed_text(["a person walks forward", "someone waves a hand", "a person jumps up"])
        self.assertEqual(texts.shape, (3, self.model.embedding_size))
        motions = self.model.embed_motion([self.walk, self.wave], stream="bone")
        self.assertEqual(motions.shape, (2, self.model.embedding_size))
        np.testing.assert_allclose(np.linalg.norm(np.vstack([texts, motions]), axis=1), 1, atol=1e-5)

    def test_files_round_trip(self):
        with tempfile.TemporaryDirectory() as d:
            coamd.save(self.walk, os.path.join(d, "walk.npy"))
            np.testing.assert_array_equal(coamd.load(os.path.join(d, "walk.npy")), self.walk)
            np.testing.assert_array_equal(np.load(os.path.join(d, "walk.npy")), self.walk)
            coamd.save(self.walk, os.path.join(d, "walk.gif"), caption="a person walks forward")
            with open(os.path.join(d, "walk.gif"), "rb") as f:
                self.assertEqual(f.read(6), b"GIF89a")
            coamd.save(self.walk, os.path.join(d, "walk.bvh"))
            with open(os.path.join(d, "walk.bvh")) as f:
                self.assertEqual(f.readline().strip(), "HIERARCHY")

    def test_errors_carry_status_and_message(self):
        def error(call, status, part):
            with self.assertRaises(coamd.Error) as caught:
                call()
            self.assertEqual(caught.exception.status_name, status)
            self.assertIn(part, caught.exception.message)

        error(lambda: coamd.Model(path="/nonexistent/bundle"), "I/O error", "/nonexistent/bundle")
        error(lambda: self.model.generate("a person walks", frames=3), "invalid argument", "frames[0] is 3")
        error(lambda: self.model.generate(["a walk", " "], frames=40), "invalid argument", "texts[1] is empty")
        error(lambda: self.model.generate("a walk", frames=40, steps=0), "invalid argument", "options.steps")
        error(lambda: self.model.generate("a walk", frames=40, cfg=float("inf")), "invalid argument", "cfg_scale")
        bad = self.walk.copy()
        bad[3, 5, 1] = np.nan
        error(lambda: self.model.recognize(bad), "numeric error", "frame 3, joint 5")
        error(lambda: self.model.embed_motion(np.zeros((10, 21, 3))), "invalid argument", "joints is 21")
        error(lambda: self.model.recognize(self.walk[:1]), "invalid argument", "1 frames")
        error(lambda: self.model.recognize(self.walk, top=0), "invalid argument", "top is 0")
        error(lambda: self.model.edit(self.walk[:3], "a jump", mode="inpaint"), "invalid argument", "3 frames")
        error(lambda: self.model.edit(self.walk, "a jump", ranges="soon"), "invalid argument", "soon")
        error(lambda: coamd.load("/nonexistent/walk.npy"), "I/O error", "/nonexistent/walk.npy")
        with self.assertRaises(ValueError):
            self.model.embed_motion(np.zeros((10, 22, 4)))
        with self.assertRaises(ValueError):
            self.model.edit(self.walk, "a jump", mode="sideways")


class DefaultModel(unittest.TestCase):
    def test_the_default_model_loads_and_generates(self):
        if not coamd.has_default_model():
            self.skipTest("this build has no default model (model/ lacks its safetensors files)")
        with coamd.Model() as model:
            motion, = model.generate("a person walks forward", frames=40, seed=1, **FAST)
            self.assertEqual(motion.shape, (40, 22, 3))
            self.assertGreater(len(model.recognize(motion, top=3)), 0)


if __name__ == "__main__":
    unittest.main()
