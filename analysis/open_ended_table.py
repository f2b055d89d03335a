"""The open-ended evaluation table (paper Table II) from recorded runs, as markdown.

    .venv/bin/python -m analysis.open_ended_table recordings/multirun/... [-o table.md]

Every run's metrics are recomputed from its ``/interaction`` messages; rows are approaches
(representation x setup x modality x pooling x agent; the baselines first), columns the
protocol metrics as mean (std) over experiments, plus how many experiments learned every
category.
"""

from __future__ import annotations

import pandas as pd

from analysis.recordings import approach_name, markdown_cli, open_ended_runs

SETUP_ORDER = {"orthographic": 0, "orbit": 1, "sphere": 2}
METRICS = [("qci", "#QCI"), ("alc", "ALC"), ("aic", "AIC"), ("gca", "GCA"), ("apa", "APA")]


def table(experiments: pd.DataFrame) -> pd.DataFrame:
    experiments = experiments.assign(
        approach=experiments.apply(approach_name, axis=1),
        complete=experiments["alc"] == experiments["categories"],
        learned=experiments["modality"] != "GOOD-like",
        instance_based=experiments["agent"] != "category_model",
        setup_order=experiments["setup"].map(SETUP_ORDER),
    ).sort_values(["learned", "instance_based", "setup_order", "views", "modality", "pooling"],
                  kind="stable")
    grouped = experiments.groupby("approach", sort=False)
    out = pd.DataFrame({"experiments": grouped.size(),
                        "all learned": grouped["complete"].sum().astype(int)})
    for key, title in METRICS:
        mean, std = grouped[key].mean(), grouped[key].std(ddof=0)
        digits = 1 if key in ("qci", "alc") else 2 if key == "aic" else 3
        out[title] = [f"{m:.{digits}f} ({s:.{digits}f})" for m, s in zip(mean, std, strict=True)]
    out["stop"] = grouped["stop_reason"].agg(lambda s: ", ".join(sorted(set(s))))
    return out.reset_index()


def main() -> None:
    markdown_cli(__doc__.splitlines()[0], "open_ended", lambda runs: table(open_ended_runs(runs)))


if __name__ == "__main__":
    main()
