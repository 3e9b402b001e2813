"""scripts/check_doc_commands.py, which checks that every command of docs/deploy.md runs and prints what the
guide shows: it runs the blocks in one shell, masks timings, reports differences and can write the outputs."""

from __future__ import annotations

import importlib.util
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
spec = importlib.util.spec_from_file_location("check_doc_commands", REPO / "scripts" / "check_doc_commands.py")
assert spec is not None and spec.loader is not None
C = importlib.util.module_from_spec(spec)
spec.loader.exec_module(C)

GUIDE = """# guide

```sh
X=hello
echo $X
```

```
hello
```

```sh
echo "site.db: 3 walks, 0.36 MB, built in 1.8 s"
```

```
site.db: 3 walks, 9.99 MB, built in 42.0 s
```

```sh
echo "$X again"
```

```
something else
```
"""


def test_the_checker_runs_blocks_in_one_shell_and_masks_timings(tmp_path, capsys):
    guide = tmp_path / "guide.md"
    guide.write_text(GUIDE)
    assert C.main([str(guide)]) == 1  # the third output differs
    out = capsys.readouterr().out
    assert "3 blocks run, 1 outputs differ" in out and "hello again" in out
    assert C.main([str(guide), "--update"]) == 0
    capsys.readouterr()
    text = guide.read_text()
    assert "```\nhello again\n```" in text and "something else" not in text
    assert "built in 1.8 s" in text  # updated to this run's words
    assert C.main([str(guide)]) == 0


def test_a_failing_block_stops_the_check(tmp_path, capsys):
    guide = tmp_path / "guide.md"
    guide.write_text("```sh\nindoornav --version\n```\n\n```sh\nfalse\necho never\n```\n")
    try:
        C.main([str(guide)])
    except SystemExit as e:
        assert e.code == 2
    else:
        raise AssertionError("a failing block must stop the check")
    assert "block 1 failed" in capsys.readouterr().err
