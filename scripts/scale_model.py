#!/usr/bin/env python3
"""The scale model of docs/scale-out.md: step time and efficiency of data-parallel training of
the paper's networks at 2, 8 and 64 ranks (weak scaling: every rank keeps the paper's per-step
batch), as coamd implements it: after the backward pass the gradients are read to the host, summed
by a ring all-reduce, written back, then AdamW steps; nothing overlaps.

  step = compute + copies + all-reduce
  all-reduce = 2 (N - 1) / N * bytes / bandwidth         (ring; latency terms left out)
  copies = 2 * bytes / pcie                               (device -> host, host -> device)
  compute = 6 * params * positions * batch / flops        (forward + backward, an estimate)

Usage: scripts/scale_model.py [--flops 20e12] [--pcie 25e9] [--bandwidths 100,25]
"""
import argparse

# name, parameters, positions per sample at which the weights apply, per-rank batch (model-spec)
NETWORKS = [
    ("autoencoder", 19e6, 32, 256),   # 64-frame windows, 4x down-sampled inside: ~32 on average
    ("recognizer", 70e6, 196, 32),    # 196 frames
    ("generator", 385e6, 49, 64),     # 49 latent tokens
]
RANKS = [2, 8, 64]


def main():
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--flops", type=float, default=20e12, help="sustained fp32 FLOP/s of one device")
    p.add_argument("--pcie", type=float, default=25e9, help="host<->device bytes/s")
    p.add_argument("--bandwidths", default="100,25", help="network Gb/s per rank, comma-separated")
    a = p.parse_args()
    bandwidths = [float(b) for b in a.bandwidths.split(",")]
    print("| network | params | gradient MB | compute ms | copies ms | Gb/s | "
          + " | ".join(f"all-reduce ms / step ms / efficiency at {n}" for n in RANKS) + " |")
    print("|" + "---|" * (6 + len(RANKS)))
    for name, params, positions, batch in NETWORKS:
        grad = 4 * params
        compute = 6 * params * positions * batch / a.flops
        copies = 2 * grad / a.pcie
        for gbps in bandwidths:
            bw = gbps * 1e9 / 8
            cells = []
            for n in RANKS:
                ring = 2 * (n - 1) / n * grad / bw
                step = compute + copies + ring
                cells.append(f"{1e3 * ring:.0f} / {1e3 * step:.0f} / {100 * compute / step:.0f}%")
            print(f"| {name} | {params / 1e6:.0f} M | {grad / 1e6:.0f} | {1e3 * compute:.0f} | {1e3 * copies:.1f} | "
                  f"{gbps:.0f} | " + " | ".join(cells) + " |")


if __name__ == "__main__":
    main()
