#!/usr/bin/python3
"""PyTorch peer for coamd's end-to-end benchmarks (issue 5).

Plain PyTorch versions of the same networks at the same shapes, written from the model spec:
the three-stream autoencoder training step (forward, three-stream loss, backward, AdamW) for the
tiny / small / paper presets, one DiT-style adaLN transformer block forward + backward, and one
generator training step (masked transformer + flow head on the masked tokens x4, AdamW).
Prints one JSON object per measurement, with the settings it ran with. scripts/bench_e2e.sh runs
it at each thread count it tries and compares coamd against the fastest.

And coamd's generation loop (issue 11, --only generate): whole generations of 196-frame motions,
unguided and guided (or the modes of --generate-guidance), at the batches of --generate-batches.
And the recognizer (issue 9): one training step of the three motion towers and the text tower
(both InfoNCE losses, backward, AdamW; --only mar), and one guidance evaluation, S and dS/dx of
the paper preset at the batches of --guidance-batches (--only mar_guidance).

Usage: /usr/bin/python3 benchmarks/peer/pytorch_peer.py [--quick]
       [--only ae|block|generator|generate|mar|mar_guidance] [--presets a,b]
       [--torch-threads N] [--generate-batches 1,32] [--generate-guidance none,guided]
       [--guidance-batches 1,32]
"""
import argparse
import json
import math
import os
import statistics
import time

import torch
import torch.nn as nn
import torch.nn.functional as F

import openblas_info

# CoAMD's bone reference of each SMPL-22 joint (spine3 = 9 is its own reference, bone 0).
BONE_REF = [3, 0, 0, 6, 1, 2, 9, 4, 5, 9, 7, 8, 9, 9, 9, 12, 13, 14, 16, 17, 18, 19]

AE_PRESETS = {  # width = latent; batch as in the peer table of opencl-notes.md
    "tiny": dict(width=64, batch=64),
    "small": dict(width=256, batch=64),
    "paper": dict(width=512, batch=16),
}


class ResBlock(nn.Module):
    def __init__(self, width, dilation, dropout):
        super().__init__()
        self.conv1 = nn.Conv1d(width, width, 3, padding=dilation, dilation=dilation)
        self.conv2 = nn.Conv1d(width, width, 1)
        self.drop = nn.Dropout(dropout)

    def forward(self, x):
        return x + self.drop(self.conv2(F.relu(self.conv1(F.relu(x)))))


def resnet(width, dropout):
    return nn.Sequential(*[ResBlock(width, d, dropout) for d in (9, 3, 1)])


class AutoEncoder(nn.Module):
    def __init__(self, width, latent, dropout=0.2, channels=66):
        super().__init__()
        self.stems = nn.ModuleList([nn.Conv1d(channels, width, 3, padding=1) for _ in range(3)])
        enc = []
        for _ in range(2):
            enc += [nn.Conv1d(width, width, 4, stride=2, padding=1), resnet(width, dropout)]
        enc += [nn.Conv1d(width, latent, 3, padding=1)]
        self.encoder = nn.Sequential(*enc)
        dec = [nn.Conv1d(latent, width, 3, padding=1), nn.ReLU()]
        for _ in range(2):
            dec += [resnet(width, dropout), nn.Upsample(scale_factor=2, mode="nearest"),
                    nn.Conv1d(width, width, 3, padding=1)]
        dec += [nn.Conv1d(width, width, 3, padding=1), nn.ReLU(), nn.Conv1d(width, channels, 3, padding=1)]
        self.decoder = nn.Sequential(*dec)

    def forward(self, streams):  # streams: 3 x (B, 66, T)
        h = sum(stem(s) for stem, s in zip(self.stems, streams)) / 3.0
        return self.decoder(self.encoder(F.relu(h)))


def three_streams(x, valid=None):  # x: (B, T, 66) -> joints, bones, motion, each (B, T, 66)
    b, t, _ = x.shape
    j = x.view(b, t, 22, 3)
    bones = (j - j[:, :, BONE_REF, :]).reshape(b, t, 66)
    motion = torch.cat([torch.zeros_like(x[:, :1]), x[:, 1:] - x[:, :-1]], dim=1)
    if valid is not None:  # (B, T) True = a real frame: bones and motion zero on padding, as ops::streams
        bones, motion = bones * valid[..., None], motion * valid[..., None]
    return x, bones, motion


def time_steps(step, warmup, repeats):
    for _ in range(warmup):
        step()
    times = []
    for _ in range(repeats):
        start = time.perf_counter()
        step()
        times.append((time.perf_counter() - start) * 1e3)
    return statistics.median(times), min(times)


def bench_ae(name, quick):
    cfg = AE_PRESETS[name]
    torch.manual_seed(0)
    model = AutoEncoder(cfg["width"], cfg["width"])
    opt = torch.optim.AdamW(model.parameters(), lr=2e-4, betas=(0.9, 0.99), weight_decay=0.0)
    x = torch.randn(cfg["batch"], 64, 66)
    target = three_streams(x)

    def step():
        opt.zero_grad(set_to_none=False)
        streams = [s.transpose(1, 2) for s in three_streams(x)]
        recon = model(streams).transpose(1, 2)
        rj, rb, rm = three_streams(recon)
        loss = (F.l1_loss(rj, target[0]) + F.l1_loss(rb, target[1]) +
                F.l1_loss(rm[:, 1:], target[2][:, 1:]))
        loss.backward()
        opt.step()

    repeats = 3 if quick or name == "paper" else 10
    median, best = time_steps(step, 2, repeats)
    params = sum(p.numel() for p in model.parameters())
    return dict(stage="ae_train_step", preset=name, batch=cfg["batch"], window=64, params=params,
                median_ms=median, min_ms=best)


class AdaLNBlock(nn.Module):
    """DiT adaLN-Zero pre-norm block as in the spec (LN without affine, eps 1e-6). dropout: of the
    attention probabilities and of the attention branch's output before its gate, as
    models::TransformerBlock trains the generator (0 in the block benchmark, as coamd's)."""

    def __init__(self, width, heads, ffn, dropout=0.0):
        super().__init__()
        self.heads = heads
        self.dropout = dropout
        self.ada = nn.Linear(width, 6 * width)
        self.q, self.k, self.v, self.o = (nn.Linear(width, width) for _ in range(4))
        self.fc1, self.fc2 = nn.Linear(width, ffn), nn.Linear(ffn, width)

    def forward(self, x, c, key_padding):  # x (B, L, W), c (B, W), key_padding (B, L) True = pad
        b, l, w = x.shape
        sa, ca, ga, sm, cm, gm = self.ada(F.silu(c)).unsqueeze(1).chunk(6, dim=-1)
        h = F.layer_norm(x, (w,), eps=1e-6) * (1 + ca) + sa
        q, k, v = (p(h).view(b, l, self.heads, -1).transpose(1, 2) for p in (self.q, self.k, self.v))
        att = (q @ k.transpose(-1, -2)) / (q.shape[-1] ** 0.5)
        att = att.masked_fill(key_padding[:, None, None, :], float("-inf")).softmax(-1)
        if self.dropout:
            att = F.dropout(att, self.dropout, self.training)
        o = self.o((att @ v).transpose(1, 2).reshape(b, l, w))
        x = x + ga * (F.dropout(o, self.dropout, self.training) if self.dropout else o)
        h = F.layer_norm(x, (w,), eps=1e-6) * (1 + cm) + sm
        return x + gm * self.fc2(F.gelu(self.fc1(h), approximate="tanh"))


BLOCK_PRESETS = {
    "tiny": dict(width=128, heads=4, batch=32),
    "small": dict(width=384, heads=6, batch=32),
    "paper": dict(width=1024, heads=16, batch=32),
}


def bench_block(name, quick):
    cfg = BLOCK_PRESETS[name]
    torch.manual_seed(0)
    w = cfg["width"]
    block = AdaLNBlock(w, cfg["heads"], 4 * w)
    x = torch.randn(cfg["batch"], 49, w, requires_grad=True)
    c = torch.randn(cfg["batch"], w, requires_grad=True)
    lengths = torch.randint(10, 50, (cfg["batch"],))
    pad = torch.arange(49)[None, :] >= lengths[:, None]
    g = torch.randn(cfg["batch"], 49, w)

    def step():
        block.zero_grad(set_to_none=False)
        x.grad = None
        (block(x, c, pad) * g).sum().backward()

    median, best = time_steps(step, 2, 3 if quick else 10)
    return dict(stage="transformer_block_fwd_bwd", preset=name, batch=cfg["batch"], tokens=49,
                width=w, heads=cfg["heads"], median_ms=median, min_ms=best)


GENERATOR_PRESETS = {  # as models::GeneratorConfig::preset; batch as in opencl-notes.md
    "tiny": dict(latent=64, width=128, layers=2, heads=4, head_width=128, head_blocks=3, text=64, batch=32),
    "small": dict(latent=256, width=384, layers=4, heads=6, head_width=512, head_blocks=6, text=256, batch=32),
    "paper": dict(latent=512, width=1024, layers=6, heads=16, head_width=1792, head_blocks=16, text=512, batch=8),
}


class FlowHead(nn.Module):
    """SimpleMLPAdaLN as in the spec: time MLP + condition Linear, residual adaLN MLP blocks."""

    def __init__(self, channels, cond, width, blocks):
        super().__init__()
        self.inp = nn.Linear(channels, width)
        self.time = nn.Sequential(nn.Linear(256, width), nn.SiLU(), nn.Linear(width, width))
        self.cond = nn.Linear(cond, width)
        self.norms = nn.ModuleList(nn.LayerNorm(width, eps=1e-6) for _ in range(blocks))
        self.adas = nn.ModuleList(nn.Linear(width, 3 * width) for _ in range(blocks))
        self.mlps = nn.ModuleList(nn.Sequential(nn.Linear(width, width), nn.SiLU(), nn.Linear(width, width))
                                  for _ in range(blocks))
        self.final_ada = nn.Linear(width, 2 * width)
        self.out = nn.Linear(width, channels)

    def forward(self, x, t, z):
        freqs = torch.exp(-torch.log(torch.tensor(10000.0)) * torch.arange(128) / 128)
        angle = t[:, None] * freqs[None]
        y = self.time(torch.cat([torch.cos(angle), torch.sin(angle)], -1)) + self.cond(z)
        sy = F.silu(y)
        x = self.inp(x)
        for norm, ada, mlp in zip(self.norms, self.adas, self.mlps):
            shift, scale, gate = ada(sy).chunk(3, dim=-1)
            x = x + gate * mlp(norm(x) * (1 + scale) + shift)
        shift, scale = self.final_ada(sy).chunk(2, dim=-1)
        return self.out(F.layer_norm(x, (x.shape[-1],), eps=1e-6) * (1 + scale) + shift)


def bench_generator(name, quick):
    """One training step: masking, transformer, flow head on the masked tokens x4, AdamW."""
    cfg = GENERATOR_PRESETS[name]
    torch.manual_seed(0)
    D, W, L, B = cfg["latent"], cfg["width"], 49, cfg["batch"]
    inp, cond = nn.Linear(D, W), nn.Linear(cfg["text"], W)
    # The presets' dropouts (models::MaskedTransformerConfig): 0.2 after the positions, of the
    # attention probabilities and of the attention branch.
    blocks = nn.ModuleList(AdaLNBlock(W, cfg["heads"], 4 * W, 0.2) for _ in range(cfg["layers"]))
    head = FlowHead(D, W, cfg["head_width"], cfg["head_blocks"])
    mask_token = nn.Parameter(torch.zeros(D))
    modules = nn.ModuleList([inp, cond, blocks, head])
    params = list(modules.parameters()) + [mask_token]
    opt = torch.optim.AdamW(params, lr=2e-4, betas=(0.9, 0.99), weight_decay=1e-5)
    latents, text = torch.randn(B, L, D), torch.randn(B, cfg["text"])
    lengths = torch.randint(10, 50, (B,))
    valid = torch.arange(L)[None, :] < lengths[:, None]
    pe = torch.zeros(L, W)
    pos = torch.arange(L)[:, None].float()
    div = torch.exp(torch.arange(0, W, 2).float() * (-torch.log(torch.tensor(10000.0)) / W))
    pe[:, 0::2], pe[:, 1::2] = torch.sin(pos * div), torch.cos(pos * div)

    def step():
        opt.zero_grad(set_to_none=False)
        ratio = torch.cos(torch.rand(B) * torch.pi / 2)
        n = (lengths * ratio).round().clamp(min=1)
        order = torch.rand(B, L).masked_fill(~valid, 2.0).argsort(-1).argsort(-1)
        masked = order < n[:, None]
        x = torch.where(masked[..., None], mask_token.expand(B, L, D), latents * valid[..., None])
        h = F.dropout(inp(x) + pe, 0.2)
        c = cond(text * (torch.rand(B, 1) >= 0.1))
        for block in blocks:
            h = block(h, c, ~valid)
        z, x1 = h[masked].repeat(4, 1), latents[masked].repeat(4, 1)
        t, x0 = torch.rand(z.shape[0]), torch.randn_like(x1)
        v = head(t[:, None] * x1 + (1 - t[:, None]) * x0, t, z)
        F.mse_loss(v, x1 - x0).backward()
        opt.step()

    median, best = time_steps(step, 2, 3 if quick or name == "paper" else 10)
    return dict(stage="generator_train_step", preset=name, batch=B, tokens=L,
                params=sum(p.numel() for p in params), median_ms=median, min_ms=best)


# The recognizer (issue 9) as models::MarConfig::preset: width = embed = text width, the text tower
# as deep as the motion streams; dropout 0.2 everywhere; captions padded to max_tokens = 32. The
# word table has coamd_bench's vocabulary (mar_vocabulary(): 2 special tokens + 20 words).
MAR_PRESETS = {
    "tiny": dict(width=64, heads=4, ffn=128, layers=2),
    "small": dict(width=256, heads=8, ffn=512, layers=4),
    "paper": dict(width=512, heads=8, ffn=1024, layers=8),
}
MAR_WORDS, MAR_TOKENS, MAR_PAD = 22, 32, 0


def sinusoidal(length, width):
    pe = torch.zeros(length, width)
    pos = torch.arange(length)[:, None].float()
    div = torch.exp(torch.arange(0, width, 2).float() * (-torch.log(torch.tensor(10000.0)) / width))
    pe[:, 0::2], pe[:, 1::2] = torch.sin(pos * div), torch.cos(pos * div)
    return pe


def gelu_tanh(x):  # coamd's encoder layers use GELU's tanh form
    return F.gelu(x, approximate="tanh")


class PooledEncoder(nn.Module):
    """models::PooledEncoder: Linear in (none for the text tower), a learned query token first, PE,
    dropout, post-norm TransformerEncoder (its four dropouts, eps 1e-5), LN, Linear of the query."""

    def __init__(self, inputs, width, heads, ffn, layers, out, dropout):
        super().__init__()
        self.inp = nn.Linear(inputs, width) if inputs else nn.Identity()
        self.query = nn.Parameter(torch.randn(width))
        self.dropout = dropout
        layer = nn.TransformerEncoderLayer(width, heads, ffn, dropout=dropout, activation=gelu_tanh,
                                           batch_first=True)
        self.encoder = nn.TransformerEncoder(layer, layers, enable_nested_tensor=False)
        self.norm = nn.LayerNorm(width)
        self.out = nn.Linear(width, out)

    def forward(self, x, pad):  # x (B, T, inputs), pad (B, T) True = padding
        h = torch.cat([self.query.expand(x.shape[0], 1, -1), self.inp(x)], 1)
        h = F.dropout(h + sinusoidal(h.shape[1], h.shape[2]), self.dropout, self.training)
        pad = torch.cat([torch.zeros_like(pad[:, :1]), pad], 1)
        return self.out(self.norm(self.encoder(h, src_key_padding_mask=pad)[:, 0]))


class Recognizer(nn.Module):
    """The MAR motion tower (joint, bone, motion encoders, LN + Linear fusion) and its text tower."""

    def __init__(self, width, heads, ffn, layers, dropout=0.2, channels=66, words=MAR_WORDS):
        super().__init__()
        self.streams = nn.ModuleList(PooledEncoder(channels, width, heads, ffn, layers, width, dropout)
                                     for _ in range(3))
        self.fuse = nn.Sequential(nn.LayerNorm(3 * width), nn.Linear(3 * width, width))
        self.words = nn.Embedding(words, width)
        self.text = PooledEncoder(None, width, heads, ffn, layers, width, dropout)

    def encode_motion(self, x, pad):  # -> the fused, joint, bone and motion embeddings
        feats = [enc(s, pad) for enc, s in zip(self.streams, three_streams(x, ~pad))]
        return [self.fuse(torch.cat(feats, -1))] + feats

    def encode_text(self, ids):  # ids (N, tokens), MAR_PAD after each text's tokens
        return self.text(self.words(ids), ids == MAR_PAD)

    def score(self, x, pad, e):  # S: 0.7 cos(fused, e) + 0.1 cos(stream, e) per stream
        return sum(w * F.cosine_similarity(f, e, dim=-1)
                   for w, f in zip((0.7, 0.1, 0.1, 0.1), self.encode_motion(x, pad)))


def cosine_matrix(a, b):
    return F.normalize(a, dim=-1, eps=1e-8) @ F.normalize(b, dim=-1, eps=1e-8).t()


def info_nce(sim, exclude, temperature):
    """ops::info_nce: symmetric InfoNCE, positives on the diagonal, off-diagonal `exclude` entries
    removed from both softmaxes."""
    n = sim.shape[0]
    logits = (sim / temperature).masked_fill(exclude & ~torch.eye(n, dtype=torch.bool), float("-inf"))
    target = torch.arange(n)
    return 0.5 * (F.cross_entropy(logits, target) + F.cross_entropy(logits.t(), target))


def word_false_negatives(ids, threshold):  # captions whose word-count vectors have a cosine > threshold
    counts = torch.zeros(ids.shape[0], MAR_WORDS).scatter_add_(1, ids, (ids != MAR_PAD).float())
    return cosine_matrix(counts, counts) > threshold


def mar_inputs(batch, frames=196):
    """coamd_bench's mar_inputs: clips of 40..196 frames padded to 196, captions of 6..14 random
    words, class i % 10 (its one-word text) for clip i."""
    x = torch.rand(batch, frames, 66) * 2 - 1
    pad = torch.arange(frames)[None, :] >= torch.randint(40, frames + 1, (batch,))[:, None]
    captions = torch.full((batch, MAR_TOKENS), MAR_PAD)
    for i, n in enumerate(torch.randint(6, 15, (batch,)).tolist()):
        captions[i, :n] = torch.randint(2, MAR_WORDS, (n,))
    classes = torch.arange(batch) % 10
    class_texts = torch.full((batch, MAR_TOKENS), MAR_PAD)
    class_texts[:, 0] = 2 + classes
    return x, pad, captions, classes, class_texts


def bench_mar(name, quick):
    """One recognizer training step (models::Recognizer::forward_enqueue + backward, AdamW at
    1e-4): the four description InfoNCEs (weights 1, 1/3, 1/3, 1/3, tau 0.1, word-count false
    negatives > 0.8) and 0.5 x the recognition InfoNCE against the class texts (tau 0.1)."""
    torch.manual_seed(0)
    model = Recognizer(**MAR_PRESETS[name]).train()
    opt = torch.optim.AdamW(model.parameters(), lr=1e-4, betas=(0.9, 0.99), eps=1e-8, weight_decay=0.0)
    B = 32
    x, pad, captions, classes, class_texts = mar_inputs(B)
    texts = torch.cat([captions, class_texts])
    same_class = classes[:, None] == classes[None, :]  # multi-label: any class of the clip is a positive

    def step():
        opt.zero_grad(set_to_none=False)
        e = model.encode_motion(x, pad)
        t = model.encode_text(texts)
        exclude = word_false_negatives(captions, 0.8)
        loss = sum(w * info_nce(cosine_matrix(f, t[:B]), exclude, 0.1)
                   for w, f in zip((1.0, 1 / 3, 1 / 3, 1 / 3), e))
        loss = loss + 0.5 * info_nce(cosine_matrix(e[0], t[B:]), same_class, 0.1)
        loss.backward()
        opt.step()

    repeats = 1 if name == "paper" else 3 if quick else 10
    median, best = time_steps(step, 1 if name == "paper" else 2, repeats)
    return dict(stage="mar_train_step", preset=name, batch=B, frames=196, tokens=MAR_TOKENS,
                params=sum(p.numel() for p in model.parameters()), median_ms=median, min_ms=best)


def bench_mar_guidance(name, quick, batches=(1, 32)):
    """One guidance evaluation (models::Recognizer::guidance): S of `batch` 196-frame clips against
    their text embeddings and dS/dx, no parameter gradient, dropout off."""
    torch.manual_seed(0)
    model = Recognizer(**MAR_PRESETS[name]).eval()
    for p in model.parameters():
        p.requires_grad_(False)
    results = []
    for batch in batches:
        x, pad = mar_inputs(batch)[:2]
        c = torch.randn(batch, MAR_PRESETS[name]["width"])

        def step():
            xg = x.clone().requires_grad_(True)
            model.score(xg, pad, c).sum().backward()  # sample b's S depends on x_b alone

        repeats = (1 if quick else 2) if batch > 1 else 3 if quick else 10
        median, best = time_steps(step, 1 if batch > 1 else 2, repeats)
        results.append(dict(stage="mar_guidance", preset="b%d" % batch, batch=batch, frames=196,
                            mar_preset=name, params=sum(p.numel() for p in model.parameters()),
                            median_ms=median, min_ms=best))
    return results


# Generation (issue 11): coamd's masked generation loop (src/generate/generate.cpp) at the shapes of
# its presets, random weights.
def cosine_schedule(steps, tokens):  # n_k, as generate::cosine_schedule
    return [max(1, round(math.cos(math.pi / 2 * (k / (steps - 1) if steps > 1 else 0.0)) * tokens))
            for k in range(steps)]


def build_generation(name):
    cfg = GENERATOR_PRESETS[name]
    torch.manual_seed(0)
    D, W = cfg["latent"], cfg["width"]
    net = nn.Module()
    net.inp, net.cond = nn.Linear(D, W), nn.Linear(cfg["text"], W)
    net.blocks = nn.ModuleList(AdaLNBlock(W, cfg["heads"], 4 * W) for _ in range(cfg["layers"]))
    net.head = FlowHead(D, W, cfg["head_width"], cfg["head_blocks"])
    net.mask_token = nn.Parameter(torch.randn(D))
    net.ae = AutoEncoder(AE_PRESETS[name]["width"], D)
    net.mar = Recognizer(**MAR_PRESETS[name])
    for p in net.parameters():
        p.requires_grad_(False)
    return net.eval(), cfg


def generate(net, cfg, batch, guided, K=12, ode="euler", ode_steps=32, scale=4.5, gamma=1.0, L=49):
    """One generation of `batch` motions of L tokens (4 L frames) as coamd's generate::generate."""
    D, W = cfg["latent"], cfg["width"]
    tokens = torch.zeros(batch, L, D)
    valid = torch.ones(batch, L, dtype=torch.bool)
    order = torch.rand(batch, L).argsort(-1)  # the random order, fixed once per sample
    schedule = cosine_schedule(K, L)
    with torch.no_grad():
        e = F.normalize(net.mar.encode_text(torch.randint(2, MAR_WORDS, (batch, 12))), dim=-1)  # once
        pe = sinusoidal(L, W)
        c = net.cond(torch.cat([e, torch.zeros_like(e)]))  # conditional and unconditional halves
    for k in range(K):
        masked = torch.zeros(batch, L, dtype=torch.bool)
        masked.scatter_(1, order[:, :schedule[k]], True)
        with torch.no_grad():
            x_in = torch.where(masked[..., None], net.mask_token.expand(batch, L, D), tokens)
            h = net.inp(x_in.repeat(2, 1, 1)) + pe
            for block in net.blocks:
                h = block(h, c, ~valid.repeat(2, 1))
            m2 = masked.repeat(2, 1)
            z = h[m2]  # [2M, W]: the conditional rows, then the unconditional ones
            x = torch.randn(z.shape[0] // 2, D)
            dt = 1.0 / ode_steps

            def velocity(x, t):  # one t for every row: the time MLP runs once, as coamd's
                v = net.head(x.repeat(2, 1), torch.full((1,), t), z)
                v_c, v_u = v.chunk(2)
                return v_u + scale * (v_c - v_u)

            for i in range(ode_steps):
                v = velocity(x, i * dt)
                if ode == "euler":
                    x = x + dt * v
                else:
                    x_pred = x + dt * v
                    x = x + 0.5 * dt * (v + velocity(x_pred, (i + 1) * dt))
            tokens[masked] = x
        if guided:  # eq. 7-8: decode, S, dS/dz through recognizer and decoder, normalised step
            zg = tokens.clone().requires_grad_(True)
            motion = net.ae.decoder(zg.transpose(1, 2)).transpose(1, 2)  # (B, 4 L, 66)
            pad = torch.zeros(batch, motion.shape[1], dtype=torch.bool)
            net.mar.score(motion, pad, e).sum().backward()
            g = zg.grad
            g = g / (g.flatten(1).norm(dim=1)[:, None, None] + 1e-8)
            tokens = tokens + gamma * g * masked[..., None]
    with torch.no_grad():
        return net.ae.decoder(tokens.transpose(1, 2)).transpose(1, 2)


def bench_generation(name, quick, batches=(1, 32), modes=("none", "guided")):
    """Time per generation of 196-frame motions, unguided ("none") and guided, at each batch."""
    net, cfg = build_generation(name)
    results = []
    for batch in batches:
        for guided in [mode == "guided" for mode in modes]:
            repeats = 3 if batch == 1 and name == "tiny" and not quick else 1
            warmup = 1 if batch == 1 else 0
            median, best = time_steps(lambda: generate(net, cfg, batch, guided), warmup, repeats)
            results.append(dict(stage="generate_guided" if guided else "generate", preset="%s_b%d" % (name, batch),
                                batch=batch, frames=196, K=12, ode="euler", ode_steps=32, cfg=4.5,
                                median_ms=median, min_ms=best, ms_per_motion=median / batch))
    return results


# Every network the harness times: kind -> (benchmark function, its presets). A later network
# (flow head, recognizer, ...) is one more entry; each result names its "stage" and "preset",
# which scripts/bench_e2e.sh matches with coamd's e2e_<stage>/<preset>/coamd benchmark.
NETWORKS = {
    "ae": (bench_ae, AE_PRESETS),
    "block": (bench_block, BLOCK_PRESETS),
    "generator": (bench_generator, GENERATOR_PRESETS),
    "generate": (bench_generation, GENERATOR_PRESETS),
    "mar": (bench_mar, MAR_PRESETS),
    "mar_guidance": (bench_mar_guidance, {"paper": MAR_PRESETS["paper"]}),  # coamd_bench's: paper only
}


def blas_info():
    """The OpenBLAS PyTorch calls (its BLAS_INFO=generic build loads libblas.so.3 = OpenBLAS)."""
    try:
        return "%s, core type %s" % tuple(openblas_info.describe().split("|"))
    except (OSError, AttributeError):
        return "not OpenBLAS"


def main():
    parser = argparse.ArgumentParser()
    parser.add_argument("--quick", action="store_true")
    parser.add_argument("--only", choices=sorted(NETWORKS))
    parser.add_argument("--presets", default="tiny,small,paper")
    parser.add_argument("--generate-batches", default="1,32", help="batches of the generation benchmark")
    parser.add_argument("--generate-guidance", default="none,guided",
                        help="generation benchmark's modes: none (unguided), guided")
    parser.add_argument("--guidance-batches", default="1,32", help="batches of the recognizer's guidance benchmark")
    parser.add_argument("--torch-threads", type=int, default=0,
                        help="torch.set_num_threads(N) first; 0 keeps PyTorch's default")
    args = parser.parse_args()
    default_threads = torch.get_num_threads()
    if args.torch_threads > 0:
        torch.set_num_threads(args.torch_threads)
    threads = os.environ.get("OPENBLAS_NUM_THREADS", "default")
    for name in args.presets.split(","):
        for kind, (fn, presets) in NETWORKS.items():
            if (args.only and args.only != kind) or name not in presets:
                continue
            if kind == "generate":
                modes = args.generate_guidance.split(",")
                if not set(modes) <= {"none", "guided"}:
                    parser.error("--generate-guidance takes none and guided, not %s" % args.generate_guidance)
                results = fn(name, args.quick, [int(b) for b in args.generate_batches.split(",")], modes)
            elif kind == "mar_guidance":
                results = fn(name, args.quick, [int(b) for b in args.guidance_batches.split(",")])
            else:
                results = [fn(name, args.quick)]
            for result in results:
                result.update(peer="pytorch " + torch.__version__, torch_threads=torch.get_num_threads(),
                              openblas_threads=threads, default_threads=default_threads, blas=blas_info())
                print(json.dumps(result), flush=True)


if __name__ == "__main__":
    main()
