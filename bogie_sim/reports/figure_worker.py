"""Trial figures (and images) drawn in a background process while the next trial runs.

Drawing and saving a trial's two or three matplotlib figures costs about as
much as the trial's detection and physics together; on two cores they can
overlap the next trial instead of waiting for it. :class:`FigureWriter`
sends each finished trial (without its images: the figures draw the paths,
the trace, the truth and the camera's footprint) to one worker process that
runs :func:`bogie_sim.reports.trial_figures.trial_figures`, and waits for
all of them when it closes, so the figures exist before a report links
them. The figures are the same bytes as drawn in the calling process. It
writes a trial's image and stage images too (:meth:`FigureWriter.submit_images`).
"""

from __future__ import annotations

import dataclasses
import os
from pathlib import Path
from types import SimpleNamespace

__all__ = ["FigureWriter", "slim_result"]


def slim_result(result):
    """``result`` without its images and stage arrays: what the figures read, cheap to send to a process."""
    frame = getattr(result, "frame", None)
    camera = getattr(frame, "camera", None)
    return dataclasses.replace(result, frame=SimpleNamespace(camera=camera) if camera is not None else None,
                               detection=None)


def _draw(result, trial_dir: str) -> list[str]:
    from bogie_sim.reports.trial_figures import trial_figures

    return [str(p) for p in trial_figures(result, Path(trial_dir))]


def _write_images(rgb, detection, trial_dir: str) -> list[str]:
    from bogie_sim.trials.experiment import write_trial_images

    return [str(p) for p in write_trial_images(rgb, detection, Path(trial_dir))]


class FigureWriter:
    """Write trials' figures in one background process (inline where there is one CPU or ``background=False``).

    Use as a context manager: leaving it waits for every figure and raises
    the first error a drawing raised.
    """

    def __init__(self, background: bool = True) -> None:
        self.background = background and (os.cpu_count() or 1) > 1
        self._pool = None
        self._futures: list = []

    def submit(self, result, trial_dir: Path) -> None:
        """Draw ``result``'s figures into ``trial_dir`` (now, or in the worker)."""
        if not self.background:
            _draw(result, str(trial_dir))
            return
        self._start()
        self._futures.append(self._pool.submit(_draw, slim_result(result), str(trial_dir)))

    def submit_images(self, rgb, detection, trial_dir: Path) -> None:
        """Write a trial's ``image.png`` and stage images into ``trial_dir`` (now, or in the worker).

        PNG encoding a 1280x960 frame and its stages costs about half a
        second a trial: on two cores it overlaps the next trial too. Only the
        image and what the stages page reads (the stages and the seams) are sent.
        """
        stages = SimpleNamespace(stages=detection.stages, seams=detection.seams) if detection is not None else None
        if not self.background:
            _write_images(rgb, stages, str(trial_dir))
            return
        self._start()
        self._futures.append(self._pool.submit(_write_images, rgb, stages, str(trial_dir)))

    def _start(self) -> None:
        if self._pool is None:
            import multiprocessing
            from concurrent.futures import ProcessPoolExecutor

            # spawn, as the sweep's workers: a forked copy of a process holding a GL context is undefined.
            self._pool = ProcessPoolExecutor(max_workers=1, mp_context=multiprocessing.get_context("spawn"))

    def close(self) -> None:
        """Wait for every submitted figure; the first drawing error is raised here."""
        try:
            for future in self._futures:
                future.result()
        finally:
            self._futures.clear()
            if self._pool is not None:
                self._pool.shutdown(wait=True, cancel_futures=True)
                self._pool = None

    def __enter__(self) -> "FigureWriter":
        return self

    def __exit__(self, *exc) -> None:
        self.close()
