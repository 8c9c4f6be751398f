"""A quick look at the environment: one episode with a simple policy, one rendered frame.

``python -m coverage_envs.demo --out DIR [--map paper-d] [--robots 3] [--seed 0]`` plays one
episode of ``grid_coverage_v0`` with a greedy policy (step onto an uncovered neighbour when
there is one, else a random valid move), prints the episode metrics and writes
``DIR/frame.png`` (the last frame) and ``DIR/metrics.json``. (``make demo`` runs the full
evaluation instead; this module is a smoke demo of the environment alone.)
"""

from __future__ import annotations

import argparse
import json
import struct
import zlib
from pathlib import Path

import numpy as np

from coverage_envs import grid_coverage_v0
from coverage_envs.actions import ACTION_DELTAS


def write_png(path: Path, image: np.ndarray) -> None:
    """Write an ``(H, W, 3)`` uint8 image as a PNG (zlib only, no imaging library needed)."""
    height, width, _ = image.shape
    raw = b"".join(b"\x00" + image[row].tobytes() for row in range(height))

    def chunk(kind: bytes, data: bytes) -> bytes:
        return struct.pack(">I", len(data)) + kind + data + struct.pack(">I", zlib.crc32(kind + data) & 0xFFFFFFFF)

    header = struct.pack(">IIBBBBB", width, height, 8, 2, 0, 0, 0)
    path.write_bytes(
        b"\x89PNG\r\n\x1a\n" + chunk(b"IHDR", header) + chunk(b"IDAT", zlib.compress(raw, 6)) + chunk(b"IEND", b"")
    )


def greedy_actions(
    observations: dict[str, np.ndarray], infos: dict[str, dict[str, object]], rng: np.random.Generator
) -> dict[str, int]:
    """Per agent: a valid move onto an uncovered cell of its window if any, else a random valid move."""
    actions = {}
    for agent, view in observations.items():
        mask = np.asarray(infos[agent]["action_mask"], dtype=bool)
        centre = view.shape[-1] // 2
        neighbours = ACTION_DELTAS[1:] + centre
        uncovered = (view[0][neighbours[:, 0], neighbours[:, 1]] == 0) & (
            view[1][neighbours[:, 0], neighbours[:, 1]] == 0
        )
        good = np.flatnonzero(uncovered & mask[1:]) + 1
        valid = np.flatnonzero(mask[1:]) + 1
        choices = good if good.size else (valid if valid.size else np.array([0]))
        actions[agent] = int(rng.choice(choices))
    return actions


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description="Play one episode and save a rendered frame.")
    parser.add_argument("--out", required=True, help="output folder")
    parser.add_argument("--map", default="paper-d", help="bundled map name or map file")
    parser.add_argument("--robots", type=int, default=3, help="number of robots")
    parser.add_argument("--seed", type=int, default=0, help="seed of the starts and the policy")
    args = parser.parse_args(argv)
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    env = grid_coverage_v0.parallel_env(map=args.map, n_robots=args.robots, render_mode="rgb_array")
    observations, infos = env.reset(seed=args.seed)
    rng = np.random.default_rng(args.seed)
    while env.agents:
        observations, _, _, _, infos = env.step(greedy_actions(observations, infos, rng))
    frame = env.render()
    assert isinstance(frame, np.ndarray)
    write_png(out / "frame.png", frame)
    metrics = env.episode_metrics()
    (out / "metrics.json").write_text(json.dumps(metrics, indent=2, default=float), encoding="utf-8")
    print(
        f"{args.map}, {args.robots} robots: coverage {metrics['coverage_rate']:.1%}, "
        f"makespan {metrics['makespan']:.1f}, steps {metrics['steps']}, collisions {metrics['collisions']}"
    )
    print(f"wrote {out / 'frame.png'} and {out / 'metrics.json'}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
