"""bench/history.py reads the saved bench/engine.py outputs: full runs only, A/B files as two runs."""

import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "bench"))
import history  # noqa: E402

RUN = """shearlab engine benchmark ({kind}); LIGGGHTS available; up to 2 threads
shearlab  N=  4000 threads=1:   {a:.2f} M particle-steps/s  (median of 3: 1, 2, 3; 15000 steps)
LIGGGHTS  N=  4000 cores=1:     4.00 M particle-steps/s  (median of 3: 4, 4, 4; contacts/atom 3.34)
shearlab  N= 16000 threads=2:  12.00 M particle-steps/s  (median of 3: 1, 2, 3; 4000 steps)
ratios shearlab/LIGGGHTS: N=4000 cores=1: {r:.2f}, N=4000 cores=2: 1.40, N=16000 cores=1: 1.50, N=16000 cores=2: 2.00
"""


def test_full_runs_are_read_and_quick_ones_left_out(tmp_path):
    (tmp_path / "engine-a.txt").write_text("# cmd   (kernel A)\n" + RUN.format(kind="full", a=8.0, r=2.0)
                                           + "# cmd   (kernel B)\n" + RUN.format(kind="full", a=6.0, r=1.5))
    (tmp_path / "engine-b.txt").write_text(RUN.format(kind="quick", a=5.0, r=1.25))
    runs = history.read_runs(tmp_path)
    assert [run["note"] for run in runs] == ["cmd   (kernel A)", "cmd   (kernel B)"]
    assert runs[0]["figures"][("shearlab", 4000, 1)] == 8.0
    assert runs[0]["figures"][("shearlab", 16000, 2)] == 12.0
    assert runs[1]["ratios"] == {(4000, 1): 1.5, (4000, 2): 1.4, (16000, 1): 1.5, (16000, 2): 2.0}
    text = history.table(runs)
    assert "engine-a.txt (kernel A)" in text and "| 4 of 4 |" not in text and "| 3 of 4 |" in text
    summary = history.column_summary(runs)
    assert summary[0] == "N = 4000, 1 core: 1.50–2.00, median 1.75, ≥ 1.5× in 2 of 2 runs"
    assert summary[1].endswith("≥ 1.5× in 0 of 2 runs")
