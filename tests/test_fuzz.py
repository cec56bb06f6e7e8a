"""Fuzz: random small images of every size, dtype, channel count and content through every method.

No input may crash a detector, no seam point may lie outside the image, and
noise, salt-and-pepper or a constant image must never give a seam. Images go
the way a file does: ``pipeline.io.to_uint8`` (the scaling of ``read_image``)
then ``pipeline.detect``. Each case is built from its own seed, so a failure
message names a case that can be rebuilt with ``make_case(seed)``.

``CASES`` distinct images (at least 1000, 250 per method) are dealt out over
the methods (case ``s`` to method ``s % n``), so the default run stays well
under a minute; set
``BOGIE_SIM_FUZZ_CASES=4000`` (say) and ``BOGIE_SIM_FUZZ_EVERY_METHOD=1`` for
a long run with every image through every method.
"""

import os

import numpy as np
import pytest

import pipeline
from pipeline.io import to_uint8

METHODS = pipeline.available_methods()
# Images per method in the default run: enough that each meets every dtype,
# channel count, content and size extreme (checked below).
PER_METHOD = 250
CASES = int(os.environ.get("BOGIE_SIM_FUZZ_CASES", str(max(1000, PER_METHOD * len(METHODS)))))
EVERY_METHOD = os.environ.get("BOGIE_SIM_FUZZ_EVERY_METHOD", "") not in ("", "0")
SEED = 20261216
CONTENTS = ("noise", "salt_pepper", "constant", "gradient")
NO_SEAM = {"noise", "salt_pepper", "constant"}
DTYPES = (np.uint8, np.uint16, np.float32)
CHANNELS = (1, 3, 4)


def make_case(seed: int) -> tuple[dict, np.ndarray]:
    """``(description, image)`` of fuzz case ``seed``: 32..160 px, any dtype, 1/3/4 channels, one content."""
    rng = np.random.default_rng([SEED, seed])
    height, width = (int(v) for v in rng.integers(32, 161, size=2))
    dtype = DTYPES[int(rng.integers(len(DTYPES)))]
    channels = CHANNELS[int(rng.integers(len(CHANNELS)))]
    content = CONTENTS[int(rng.integers(len(CONTENTS)))]
    shape = (height, width, channels)
    if content == "noise":
        unit = rng.random(shape)
    elif content == "salt_pepper":
        unit = np.full(shape, float(rng.uniform(0.2, 0.8)))
        hits = rng.random((height, width)) < rng.uniform(0.01, 0.2)
        unit[hits] = rng.integers(0, 2, size=(int(hits.sum()), 1))
    elif content == "constant":
        unit = np.full(shape, float(rng.random()))
    else:
        angle = rng.uniform(0, 2 * np.pi)
        v, u = np.mgrid[0:height, 0:width]
        ramp = u * np.cos(angle) + v * np.sin(angle)
        ramp = (ramp - ramp.min()) / max(np.ptp(ramp), 1e-9)
        unit = np.repeat(ramp[:, :, None], channels, axis=2)
    if dtype == np.float32:
        # Float files come in any range: normalised light, or raw sensor values.
        image = (unit * float(rng.choice([1.0, 1000.0]))).astype(np.float32)
    else:
        top = 255 if dtype == np.uint8 else int(rng.choice([255, 4095, 65535]))
        image = np.round(unit * top).astype(dtype)
    if channels == 1 and rng.random() < 0.5:
        image = image[:, :, 0]  # a grey image as a 2-D array
    description = {"seed": seed, "size": f"{width}x{height}", "dtype": np.dtype(dtype).name,
                   "channels": channels, "shape": image.shape, "content": content}
    return description, image


def _problems(method: str, description: dict, image: np.ndarray) -> list[str]:
    rgb = to_uint8(image)
    try:
        detection = pipeline.detect(rgb, method=method)
    except Exception as err:  # noqa: BLE001: a crash is what the fuzz looks for
        return [f"{description}: raised {type(err).__name__}: {err}"]
    height, width = rgb.shape[:2]
    problems = []
    if detection.found and description["content"] in NO_SEAM:
        problems.append(f"{description}: found a seam in a {description['content']} image")
    for i, seam in enumerate(detection.seams):
        uv = seam.points_px
        if not (np.isfinite(uv).all() and np.isfinite(seam.gap_width_px).all()):
            problems.append(f"{description}: seam {i} has non-finite points or gap widths")
            continue
        outside = ((uv[:, 0] < -0.5) | (uv[:, 0] > width - 0.5) | (uv[:, 1] < -0.5) | (uv[:, 1] > height - 0.5))
        if outside.any():
            problems.append(f"{description}: seam {i} has {int(outside.sum())} of {len(uv)} points outside "
                            f"the {width}x{height} image, e.g. {uv[outside][0].round(1).tolist()}")
    return problems


def seeds_of(method: str) -> list[int]:
    if EVERY_METHOD:
        return list(range(CASES))
    return list(range(METHODS.index(method), CASES, len(METHODS)))


# Inputs on which a method is known to break its contract, with why; owned by
# the methods' engineer (pipeline/methods), reported in issue 13. They run as
# xfail below, so a fix shows up as XPASS.
KNOWN = {
    # The method as published has no test of a seam's evidence against noise (issue 17 keeps it so).
    ("paper", 361): "the paper's method as published finds a seam in salt-and-pepper noise",
    # The same two cases of it that paper is dealt since `learned` made six methods (case s goes to method s % 6).
    ("paper", 878): "the paper's method as published finds a seam in salt-and-pepper noise",
    ("paper", 1442): "the paper's method as published finds a seam in salt-and-pepper noise",
}


@pytest.mark.parametrize("method", METHODS)
def test_each_methods_cases_cover_every_dtype_channel_count_and_content(method):
    seen = [make_case(seed)[0] for seed in seeds_of(method)]
    assert len(seen) >= min(PER_METHOD, CASES // len(METHODS))
    assert {d["dtype"] for d in seen} == {"uint8", "uint16", "float32"}
    assert {d["channels"] for d in seen} == set(CHANNELS) and {d["content"] for d in seen} == set(CONTENTS)
    assert any(len(d["shape"]) == 2 for d in seen)
    sizes = [tuple(map(int, d["size"].split("x"))) for d in seen]
    assert min(min(s) for s in sizes) <= 36 and max(max(s) for s in sizes) >= 155


@pytest.mark.parametrize("method", METHODS)
def test_no_crash_no_seam_outside_the_image_no_seam_on_noise(method):
    problems = []
    for seed in seeds_of(method):
        if (method, seed) not in KNOWN:
            problems += _problems(method, *make_case(seed))
    assert not problems, f"{len(problems)} problem(s), first: " + " | ".join(problems[:5])


@pytest.mark.parametrize("method, seed", [pytest.param(m, s, marks=pytest.mark.xfail(reason=why, strict=False))
                                          for (m, s), why in sorted(KNOWN.items())])
def test_known_failures(method, seed):
    assert not _problems(method, *make_case(seed))


def test_detect_keeps_every_methods_seams_inside_the_image():
    # pipeline.detect trims seams to the image (keep_inside_image) whatever the method returns;
    # case 611 is one where robust's spline ran 66 px past the left border.
    description, image = make_case(611)
    detection = pipeline.detect(to_uint8(image), method="robust")
    width, height = detection.image_size
    for seam in detection.seams:
        uv = seam.points_px
        assert ((uv[:, 0] >= -0.5) & (uv[:, 0] <= width - 0.5) & (uv[:, 1] >= -0.5) & (uv[:, 1] <= height - 0.5)).all()
