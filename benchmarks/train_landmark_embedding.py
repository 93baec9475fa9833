"""Train the landmark miner's visual-similarity embedding (core/landmark_embedding.py) here.

Views come from the PyBullet ``procedural-small`` train scenes: per scene, ``--anchors`` random
navigable poses and, for each, a second render from a pose-nearby viewpoint (within 0.15 m and
15 deg): the positive pair. Negatives are the batch's pose-far views (other scenes, or > 1 m /
> 45 deg away in the same scene). The last ``--val-scenes`` scenes are held out and scored by
top-1 retrieval: is an anchor's nearest view (of all held-out second renders) its own partner?

    python benchmarks/train_landmark_embedding.py            # writes core/data/landmark_embedding.npz

Deterministic under ``--seed``; the rendered views are cached in ``--cache`` so retraining skips
the renders.
"""

from __future__ import annotations

import argparse
import math
import time
from pathlib import Path

import numpy as np
import torch

from core.landmark_embedding import (
    EMBEDDING_FILE,
    ViewEmbeddingNet,
    contrastive_loss,
    preprocess,
    save_embedding,
)
from core.types import CameraSpec, MotionSpec, Pose


def render_pairs(*, scenes: int, anchors: int, seed: int) -> dict[str, np.ndarray]:
    from core.plugins import get_registry

    backend = get_registry().instantiate(
        "backend", "pybullet", {}, "train_landmark_embedding", injected={"camera": CameraSpec(), "motion": MotionSpec()}
    )
    rng = np.random.default_rng(seed)
    a_rgb, b_rgb, poses, scene_ids = [], [], [], []
    for s, scene in enumerate(backend.scenes(split="train")[:scenes]):
        backend.load(scene_id=scene)
        grid = backend.navigability()
        cells = np.argwhere(grid.traversable)
        made = 0
        while made < anchors:
            r, c = cells[rng.integers(len(cells))]
            x, y = grid.cell_to_world(int(r), int(c))
            h = rng.uniform(-math.pi, math.pi)
            ang, rad = rng.uniform(-math.pi, math.pi), rng.uniform(0.0, 0.15)
            x2, y2 = x + rad * math.cos(ang), y + rad * math.sin(ang)
            if not grid.is_traversable(x2, y2):
                continue
            h2 = h + math.radians(rng.uniform(-15.0, 15.0))
            a_rgb.append(backend.render(pose=Pose(x, y, h)).rgb)
            b_rgb.append(backend.render(pose=Pose(x2, y2, h2)).rgb)
            poses.append((x, y, h))
            scene_ids.append(s)
            made += 1
        print(f"rendered {scene}: {anchors} pairs", flush=True)
    backend.close()
    return {"a": np.stack(a_rgb), "b": np.stack(b_rgb), "poses": np.array(poses), "scene": np.array(scene_ids)}


def far_matrix(poses: np.ndarray, scene: np.ndarray) -> torch.Tensor:
    d = np.hypot(poses[:, None, 0] - poses[None, :, 0], poses[:, None, 1] - poses[None, :, 1])
    dh = np.abs(np.angle(np.exp(1j * (poses[:, None, 2] - poses[None, :, 2]))))
    near = (scene[:, None] == scene[None, :]) & (d < 1.0) & (dh < math.radians(45.0))
    return torch.from_numpy(~near)


def augment(x: torch.Tensor, generator: torch.Generator) -> torch.Tensor:
    """Brightness x U(0.75, 1.25) per image and a little pixel noise: robust to exposure."""
    gain = 0.75 + 0.5 * torch.rand(x.shape[0], 1, 1, 1, generator=generator)
    noise = 0.02 * torch.randn(x.shape, generator=generator)
    return (x * gain + noise).clamp_(0.0, 1.0)


def top1_retrieval(model: ViewEmbeddingNet, a: torch.Tensor, b: torch.Tensor) -> float:
    model.eval()
    with torch.no_grad():
        za, zb = model(a), model(b)
    return float(((za @ zb.T).argmax(dim=1) == torch.arange(len(a))).float().mean())


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--scenes", type=int, default=10)
    parser.add_argument("--val-scenes", type=int, default=2)
    parser.add_argument("--anchors", type=int, default=80)
    parser.add_argument("--epochs", type=int, default=40)
    parser.add_argument("--batch", type=int, default=128)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--cache", type=Path, default=Path("/tmp/landmark_embedding_views.npz"))
    parser.add_argument("--out", type=Path, default=EMBEDDING_FILE)
    args = parser.parse_args()
    torch.manual_seed(args.seed)
    torch.set_num_threads(1)
    started = time.perf_counter()
    if args.cache.is_file():
        data = dict(np.load(args.cache))
    else:
        data = render_pairs(scenes=args.scenes, anchors=args.anchors, seed=args.seed)
        np.savez_compressed(args.cache, **data)
    render_s = time.perf_counter() - started
    a, b = preprocess(data["a"]), preprocess(data["b"])
    val = data["scene"] >= data["scene"].max() + 1 - args.val_scenes
    train_idx = np.flatnonzero(~val)
    far = far_matrix(data["poses"], data["scene"])
    model = ViewEmbeddingNet()
    optimizer = torch.optim.Adam(model.parameters(), lr=1e-3, weight_decay=1e-5)
    generator = torch.Generator().manual_seed(args.seed)
    print(f"views: {len(a)} pairs ({len(train_idx)} train, {int(val.sum())} held out); "
          f"untrained top-1 retrieval on held-out {top1_retrieval(model, a[val], b[val]):.3f}")  # fmt: skip
    for epoch in range(args.epochs):
        model.train()
        order = train_idx[torch.randperm(len(train_idx), generator=generator).numpy()]
        losses = []
        for start in range(0, len(order) - 1, args.batch):
            idx = order[start : start + args.batch]
            za = model(augment(a[idx], generator))
            zb = model(augment(b[idx], generator))
            loss = contrastive_loss(a=za, b=zb, far=far[idx][:, idx])
            optimizer.zero_grad()
            loss.backward()
            optimizer.step()
            losses.append(loss.item())
        if epoch % 5 == 4 or epoch == args.epochs - 1:
            print(f"epoch {epoch + 1}: loss {np.mean(losses):.3f}, held-out top-1 "
                  f"{top1_retrieval(model, a[val], b[val]):.3f} (chance {1 / max(int(val.sum()), 1):.3f})",
                  flush=True)  # fmt: skip
    save_embedding(model=model.eval(), path=args.out)
    print(f"wrote {args.out} ({args.out.stat().st_size / 1024:.0f} KB); renders {render_s:.0f} s, "
          f"total {time.perf_counter() - started:.0f} s")  # fmt: skip


if __name__ == "__main__":
    main()
