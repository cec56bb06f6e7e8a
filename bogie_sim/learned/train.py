"""`bogie-sim train`: the seam segmenter trained on a `bogie-sim dataset` folder, exported to ONNX.

Recipe (every number is a :class:`TrainRecipe` field, written to the model card):

- each sample: a training image reduced to the network's scale (long side
  ``side_px``) times a random zoom, the gap mask reduced with it by area
  averaging (the target: the pixels more than ``touch_fraction`` gap);
- shop-photograph augmentations on the whole reduced image, before the
  normalisation the detector applies (:mod:`pipeline.methods.learned_input`):
  exposure (gain and gamma), colour cast (a gain per channel), defocus blur,
  sensor noise, JPEG compression; flips and transposes;
- a ``crop_px`` square crop, most centred near the seam (the rest anywhere:
  the network must learn to say "no seam" too);
- loss: binary cross-entropy plus soft Dice (the gap is ~1 % of the pixels);
  AdamW, cosine learning rate; one thread, fixed seed;
- after every epoch, loss and Dice on the validation split (whole images at
  the detector's own scale); the epoch with the best validation Dice is
  exported.
"""

from __future__ import annotations

import json
import time
from dataclasses import asdict, dataclass
from pathlib import Path

import cv2
import numpy as np

from bogie_sim.files import output_dir, write_bytes_atomic, write_json_atomic, write_text_atomic
from pipeline.methods.learned_input import MULTIPLE, normalise, pad_to_multiple

__all__ = ["TrainRecipe", "train", "load_split", "augment"]


@dataclass(frozen=True)
class TrainRecipe:
    epochs: int = 16
    steps_per_epoch: int = 25
    batch: int = 8
    crop_px: int = 112
    side_px: int = 320
    zoom: tuple[float, float] = (0.75, 1.3)
    seam_crop_fraction: float = 0.7
    touch_fraction: float = 0.05  # a reduced pixel is gap in the target when more than this of it is
    lr: float = 5e-3
    weight_decay: float = 1e-4
    widths: tuple[int, ...] = (8, 16, 32, 64, 128)
    seed: int = 0
    minutes: float = 25.0  # a safety stop only: a run cut by it is not the recipe's
    # Augmentation strengths.
    exposure_log_gain: float = 0.7
    gamma_log: float = 0.35
    cast_log_sigma: float = 0.12
    blur_p: float = 0.35
    blur_sigma: tuple[float, float] = (0.3, 1.3)
    noise_sigma: tuple[float, float] = (0.0, 0.05)
    jpeg_p: float = 0.5
    jpeg_quality: tuple[int, int] = (30, 95)


def load_split(data: Path, split: str) -> list[tuple[str, np.ndarray, np.ndarray]]:
    """``(id, rgb, gap mask as 0/1 float32)`` of every item of one split."""
    ids = [line.strip() for line in (data / f"{split}.txt").read_text().splitlines() if line.strip()]
    out = []
    for item in ids:
        bgr = cv2.imread(str(data / "images" / f"{item}.png"), cv2.IMREAD_COLOR)
        gap = cv2.imread(str(data / "masks" / "gap" / f"{item}.png"), cv2.IMREAD_GRAYSCALE)
        if bgr is None or gap is None:
            raise FileNotFoundError(f"{data}: item {item} of {split}.txt has no image or gap mask")
        out.append((item, cv2.cvtColor(bgr, cv2.COLOR_BGR2RGB), (gap > 127).astype(np.float32)))
    return out


def _reduce(rgb: np.ndarray, gap: np.ndarray, scale: float, touch: float) -> tuple[np.ndarray, np.ndarray]:
    """The image reduced by area averaging, and the target: 1 where a reduced pixel holds more than ``touch`` of gap.

    Not the fraction itself: a gap narrower than a pixel of the network's
    image covers less than half of every pixel it crosses, and a mask thresholded
    at 0.5 would break up. The band of pixels it touches is unbroken, on
    average one network pixel wider than the gap (:mod:`pipeline.methods.learned`
    takes that pixel off the width).
    """
    h, w = gap.shape
    size = (max(MULTIPLE, int(round(w * scale))), max(MULTIPLE, int(round(h * scale))))
    fraction = cv2.resize(gap, size, interpolation=cv2.INTER_AREA)
    return cv2.resize(rgb, size, interpolation=cv2.INTER_AREA), (fraction > touch).astype(np.float32)


def augment(rgb: np.ndarray, rng: np.random.Generator, r: TrainRecipe) -> np.ndarray:
    """The shop-photograph augmentations of one uint8 RGB image (returns uint8 RGB)."""
    x = rgb.astype(np.float32) / 255.0
    if rng.random() < r.blur_p:
        x = cv2.GaussianBlur(x, (0, 0), float(rng.uniform(*r.blur_sigma)))
    gain = np.exp(rng.uniform(-r.exposure_log_gain, r.exposure_log_gain))
    cast = np.exp(rng.normal(0.0, r.cast_log_sigma, 3)).astype(np.float32)
    x = np.clip(x * gain * cast, 0.0, 1.0) ** np.exp(rng.uniform(-r.gamma_log, r.gamma_log))
    sigma = rng.uniform(*r.noise_sigma)
    if sigma > 0:
        # Shot noise grows with the signal; read noise does not.
        x = x + rng.normal(0.0, 1.0, x.shape).astype(np.float32) * sigma * np.sqrt(0.3 + x)
    out = np.clip(np.rint(x * 255.0), 0, 255).astype(np.uint8)
    if rng.random() < r.jpeg_p:
        q = int(rng.integers(r.jpeg_quality[0], r.jpeg_quality[1] + 1))
        ok, enc = cv2.imencode(".jpg", cv2.cvtColor(out, cv2.COLOR_RGB2BGR), [cv2.IMWRITE_JPEG_QUALITY, q])
        out = cv2.cvtColor(cv2.imdecode(enc, cv2.IMREAD_COLOR), cv2.COLOR_BGR2RGB)
    return out


def _sample(item, rng: np.random.Generator, r: TrainRecipe) -> tuple[np.ndarray, np.ndarray]:
    """One augmented ``(3, crop, crop)`` input and its ``(1, crop, crop)`` target."""
    _, rgb, gap = item
    scale = r.side_px / float(max(gap.shape)) * np.exp(rng.uniform(np.log(r.zoom[0]), np.log(r.zoom[1])))
    small, target = _reduce(rgb, gap, scale, r.touch_fraction)
    x = normalise(augment(small, rng, r))
    c = r.crop_px
    # An image smaller than the crop is padded (edge values, no gap).
    ph, pw = max(0, c - target.shape[0]), max(0, c - target.shape[1])
    if ph or pw:
        x = np.pad(x, ((0, 0), (0, ph), (0, pw)), mode="edge")
        target = np.pad(target, ((0, ph), (0, pw)))
    h, w = target.shape
    ys, xs = np.nonzero(target > 0.5)
    if len(ys) and rng.random() < r.seam_crop_fraction:
        k = int(rng.integers(len(ys)))
        y0 = int(np.clip(ys[k] - c // 2 + rng.integers(-c // 3, c // 3 + 1), 0, h - c))
        x0 = int(np.clip(xs[k] - c // 2 + rng.integers(-c // 3, c // 3 + 1), 0, w - c))
    else:
        y0, x0 = int(rng.integers(0, h - c + 1)), int(rng.integers(0, w - c + 1))
    x = x[:, y0:y0 + c, x0:x0 + c]
    t = target[y0:y0 + c, x0:x0 + c][None]
    # Flips and a transpose: a seam runs any way across the frame.
    if rng.random() < 0.5:
        x, t = x[:, :, ::-1], t[:, :, ::-1]
    if rng.random() < 0.5:
        x, t = x[:, ::-1], t[:, ::-1]
    if rng.random() < 0.5:
        x, t = x.transpose(0, 2, 1), t.transpose(0, 2, 1)
    return np.ascontiguousarray(x), np.ascontiguousarray(t)


def _loss(torch, logits, target):
    bce = torch.nn.functional.binary_cross_entropy_with_logits(logits, target)
    p = torch.sigmoid(logits)
    dice = 1.0 - (2.0 * (p * target).sum() + 1.0) / (p.sum() + target.sum() + 1.0)
    return bce + dice


def _validate(torch, model, val, r: TrainRecipe) -> dict:
    """Loss and Dice (prediction > 0.5 against target > 0.5) over the validation images at the detector's scale."""
    model.eval()
    losses, inter, total = [], 0.0, 0.0
    with torch.no_grad():
        for _, rgb, gap in val:
            small, target = _reduce(rgb, gap, r.side_px / float(max(gap.shape)), r.touch_fraction)
            x = pad_to_multiple(normalise(small))
            t = np.zeros(x.shape[1:], np.float32)
            t[: target.shape[0], : target.shape[1]] = target
            logits = model(torch.from_numpy(x[None]))
            tt = torch.from_numpy(t[None, None])
            losses.append(float(_loss(torch, logits, tt)))
            pred = (logits[0, 0].numpy() > 0.0)[: target.shape[0], : target.shape[1]]
            truth = target > 0.5
            inter += float((pred & truth).sum())
            total += float(pred.sum() + truth.sum())
    model.train()
    return {"val_loss": float(np.mean(losses)), "val_dice": 2.0 * inter / max(total, 1.0)}


def _export_onnx(torch, model, path: Path, side_px: int) -> Path:
    import io

    model.eval()
    buffer = io.BytesIO()
    dummy = torch.zeros(1, 3, side_px * 3 // 4, side_px)
    torch.onnx.export(model, dummy, buffer, input_names=["image"], output_names=["logit"],
                      dynamic_axes={"image": {2: "height", 3: "width"}, "logit": {2: "height", 3: "width"}},
                      opset_version=17, dynamo=False)
    return write_bytes_atomic(path, buffer.getvalue())


def _curves_figure(history: list[dict], path: Path, title: str) -> Path:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from bogie_sim.reports.trial_figures import save_figure

    epochs = [h["epoch"] for h in history]
    fig, (a, b) = plt.subplots(1, 2, figsize=(9, 3.4))
    a.plot(epochs, [h["train_loss"] for h in history], label="train (augmented crops)")
    a.plot(epochs, [h["val_loss"] for h in history], label="val (whole images)")
    a.set_xlabel("epoch")
    a.set_ylabel("BCE + Dice loss")
    a.legend()
    b.plot(epochs, [h["val_dice"] for h in history], color="C2")
    b.set_xlabel("epoch")
    b.set_ylabel("val Dice (gap mask)")
    b.set_ylim(0, 1)
    fig.suptitle(title, fontsize=9)
    return save_figure(fig, path)


def train(data: str | Path, out: str | Path, recipe: TrainRecipe = TrainRecipe(), log=print) -> dict:
    """Train, validate every epoch, export the best epoch to ``OUT/seam_unet.onnx``; returns the summary."""
    import torch

    from bogie_sim.learned.unet import SeamUNet, count_parameters

    data = Path(data)
    if not (data / "annotations.json").is_file():
        raise FileNotFoundError(f"--data {data}: no annotations.json (expected a folder written by `bogie-sim dataset`)")
    out = output_dir(out, "--out")
    torch.set_num_threads(1)
    torch.manual_seed(recipe.seed)
    rng = np.random.default_rng(recipe.seed)
    train_set, val = load_split(data, "train"), load_split(data, "val")
    if not train_set or not val:
        raise ValueError(f"--data {data}: the train and val splits must both hold images "
                         f"(train {len(train_set)}, val {len(val)})")
    model = SeamUNet(recipe.widths)
    opt = torch.optim.AdamW(model.parameters(), lr=recipe.lr, weight_decay=recipe.weight_decay)
    total_steps = recipe.epochs * recipe.steps_per_epoch
    sched = torch.optim.lr_scheduler.OneCycleLR(opt, max_lr=recipe.lr, total_steps=total_steps, pct_start=0.1)
    history, best, best_state = [], -1.0, None
    start = time.monotonic()
    stopped_early = False
    for epoch in range(1, recipe.epochs + 1):
        losses = []
        for _ in range(recipe.steps_per_epoch):
            batch = [_sample(train_set[int(rng.integers(len(train_set)))], rng, recipe) for _ in range(recipe.batch)]
            x = torch.from_numpy(np.stack([b[0] for b in batch]))
            t = torch.from_numpy(np.stack([b[1] for b in batch]))
            loss = _loss(torch, model(x), t)
            opt.zero_grad()
            loss.backward()
            opt.step()
            sched.step()
            losses.append(float(loss.detach()))
        record = {"epoch": epoch, "train_loss": float(np.mean(losses)), **_validate(torch, model, val, recipe),
                  "minutes": (time.monotonic() - start) / 60.0}
        history.append(record)
        log(f"epoch {epoch}: train loss {record['train_loss']:.4f}, val loss {record['val_loss']:.4f}, "
            f"val dice {record['val_dice']:.3f} ({record['minutes']:.1f} min)")
        if record["val_dice"] > best:
            best, best_epoch = record["val_dice"], epoch
            best_state = {k: v.detach().clone() for k, v in model.state_dict().items()}
        if record["minutes"] > recipe.minutes and epoch < recipe.epochs:
            stopped_early = True
            log(f"stopped after epoch {epoch}: over {recipe.minutes} min (not the full recipe)")
            break
    model.load_state_dict(best_state)
    onnx_path = _export_onnx(torch, model, out / "seam_unet.onnx", recipe.side_px)
    annotations = json.loads((data / "annotations.json").read_text())
    summary = {
        "recipe": asdict(recipe), "parameters": count_parameters(model), "best_epoch": best_epoch,
        "best_val_dice": best, "stopped_early": stopped_early, "history": history,
        "data": {"folder": str(data), "description": annotations["info"]["description"],
                 "train": len(train_set), "val": len(val)},
        "onnx": str(onnx_path),
    }
    write_json_atomic(out / "training.json", summary)
    figure = _curves_figure(history, out / "training_curves.png",
                            f"trained on {len(train_set)} testbed images ({annotations['info']['description']}), "
                            f"validated on {len(val)}")
    summary["figure"] = str(figure)
    write_text_atomic(out / "model_card.md", model_card(summary, data))
    return summary


def model_card(summary: dict, data: Path) -> str:
    """The model card: what the network is, the data it saw (from the data set's own card), the recipe, its curves."""
    r = summary["recipe"]
    d = summary["data"]
    card = (data / "README.md").read_text() if (data / "README.md").is_file() else ""
    trained_on = (f"{d['train']} training and {d['val']} validation images of {d['description']} "
                  f"(rendered only: no real photograph)")
    lines = [
        "# Model card: seam_unet.onnx", "",
        f"U-Net, widths {r['widths']}, {summary['parameters']:,} parameters; input: the frame reduced to a long "
        f"side of {r['side_px']} px, each channel normalised over the image; output: the probability that a pixel "
        "is gap.", "",
        f"**Trained on**: {trained_on}.", "",
        f"Best validation Dice {summary['best_val_dice']:.3f} at epoch {summary['best_epoch']} of {r['epochs']} "
        f"(the {d['val']} validation images)" + (", stopped early by the time limit" if summary["stopped_early"] else "") + ".", "",
        "## Recipe", "", "`bogie-sim train --data DIR --out MODEL` with the defaults: ", "",
        "| field | value |", "|---|---|"]
    lines += [f"| {k} | {v} |" for k, v in r.items()]
    lines += ["", "## Curves", "", "![training curves](training_curves.png)", "",
              "| epoch | train loss | val loss | val Dice | minutes |", "|---|---|---|---|---|"]
    lines += [f"| {h['epoch']} | {h['train_loss']:.4f} | {h['val_loss']:.4f} | {h['val_dice']:.3f} | {h['minutes']:.1f} |"
              for h in summary["history"]]
    if card:
        lines += ["", "## The training data (its card)", "", ("\n" + card).replace("\n# ", "\n### ").replace("\n## ", "\n#### ").strip()]
    return "\n".join(lines) + "\n"
