"""One scene whose page cannot be built does not take the report down: its row says why, the others stand."""

from __future__ import annotations

from compare.report import write_report


def test_a_scene_whose_results_cannot_be_read_fails_alone_in_the_index(tmp_path):
    from batch_helpers import FAKE, scene_dir

    from compare.batch import build_rows, read_result, run_batch

    scenes = scene_dir(tmp_path, ("a", "b"))
    out = tmp_path / "out"
    summary = run_batch([scenes], out=out, backend=FAKE, report=False)
    assert summary.ok
    outcomes = {o.entry.id: o for o in summary.outcomes}
    entries = [o.entry for o in summary.outcomes]

    def read(folder, entry):
        if entry.name == "a":
            raise ValueError("a damaged result")
        return read_result(folder, entry)

    index = write_report(out, build_rows(out, entries, outcomes), settings={}, read=read).read_text()
    assert "its page could not be written: ValueError: a damaged result" in index
    assert 'href="b/index.html' in index and not (out / "a" / "index.html").exists()
    assert (out / "b" / "index.html").is_file()
