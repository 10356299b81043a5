"""Defects fixed in session 10 (the closing note lists them), each with a test that fails
on the earlier code."""
import json

SMALL = ["--generations", "3", "--particles", "4", "--random-draws", "3", "--quiet"]


def _cli(capsys, *argv):
    from tilt_optimizer.app.cli import main

    code = main(list(argv))
    out, err = capsys.readouterr()
    return code, out, err


def test_a_figure_that_fails_leaves_the_figures_written_before_it_in_the_report(tmp_path, capsys, monkeypatch):
    """The report listed figures=[] after a figure error although field.png was written."""
    from matplotlib.figure import Figure

    real = Figure.savefig

    def savefig(self, fname, *a, **kw):
        if str(fname).endswith("error_map.png"):
            raise OSError("disk full (test)")
        return real(self, fname, *a, **kw)

    monkeypatch.setattr(Figure, "savefig", savefig)
    out = tmp_path / "run"
    code, _, err = _cli(capsys, "optimize", "peaks20", *SMALL, "--out", str(out))
    assert code == 0, err
    assert "the figures could not be drawn" in err
    report = json.loads((out / "report.json").read_text())
    assert report["figures"] == ["field.png"] and "disk full (test)" in report["figure_error"]
    assert (out / "field.png").stat().st_size > 0 and not (out / "error_map.png").exists()
