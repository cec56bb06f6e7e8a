"""Named scenes of a development sweep rendered as a small data set, for tests that judge a detector on them.

Only development sweeps (``experiments/dev_sweeps/``, apart from every judging
seed): a test may look at these scenes as closely as it likes.
"""

import json
from pathlib import Path

from bogie_sim.trials.dataset import dataset_items, render_item
from bogie_sim.trials.sweep import load_sweep

SHOP_TRAIN = "experiments/dev_sweeps/shop_train.toml"


def render_dev_scenes(out: Path, ids: set[str], sweep_path: str = SHOP_TRAIN) -> list[dict]:
    """Render the items ``ids`` (``p0006-s71000`` ...) of the sweep into ``out`` (images, cameras, items/)."""
    sweep, base = load_sweep(sweep_path)
    (out / "items").mkdir(parents=True, exist_ok=True)
    last = max(int(i[1:5]) for i in ids)
    records = []
    for item in dataset_items(sweep, base, limit=last + 1):
        if item.item_id in ids:
            record = render_item(item, out)
            (out / "items" / f"{item.item_id}.json").write_text(json.dumps(record))
            records.append(record)
    assert {r["id"] for r in records} == set(ids), "a named scene is not in the sweep"
    return records


def dev_scenes_fixture(*ids: str, sweep_path: str = SHOP_TRAIN):
    """A module-scoped pytest fixture of the named scenes, rendered once per module: ``(folder, records)``.

    ``records`` in the sweep's order; ``sweep_path`` a development sweep.
    """
    import pytest

    @pytest.fixture(scope="module")
    def rendered(tmp_path_factory):
        out = tmp_path_factory.mktemp("dev_scenes")
        return out, render_dev_scenes(out, set(ids), sweep_path)

    return rendered
