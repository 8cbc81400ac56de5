"""What the audit commands share: the output formats, ``--out`` files, ``--episodes``, warnings."""

from __future__ import annotations

import enum
import json
import sys
from pathlib import Path

from hacaudit_cli.terminal import EXIT_USAGE, EXIT_WRITE_FAILED, err, fail, out, say


class Format(str, enum.Enum):
    text = "text"
    json = "json"
    markdown = "markdown"
    html = "html"


class CheckFormat(str, enum.Enum):
    """``check``'s formats: a gate's lines, not a page."""

    text = "text"
    json = "json"
    markdown = "markdown"


def say_truncated(report) -> None:
    """A warning on stderr when the report's log is truncated."""
    m = report.meta
    if m.truncated:
        err.print(
            f"warning: {m.path} is truncated (a killed run?): using its {m.episodes} complete "
            f"episodes, {m.incomplete_episodes} incomplete left out", soft_wrap=True)


def check_out(path: Path | None, fmt: Format, overwrite: bool = False) -> None:
    """``--out``: a file that can be written (else exit 5, one line), not with text output;
    an existing one only with ``--overwrite`` (exit 2)."""
    if path is None:
        return
    if fmt is Format.text:
        fail("--out goes with --format json, markdown or html", EXIT_USAGE)
    if path.exists() and not path.is_dir() and not overwrite:
        fail(f"{path} exists (pass --overwrite to replace it)", EXIT_USAGE)
    check_writable(path, "--out")


def check_writable(path: Path | None, option: str) -> None:
    """An output file that can be written, its missing folders made when it is (exit 5, one
    line, before any work otherwise): not a folder, under a folder that is one and that this
    process may write into."""
    import os

    if path is None:
        return
    if path.is_dir():
        fail(f"cannot write {option} {path}: it is a directory", EXIT_WRITE_FAILED)
    folder = path.parent if str(path.parent) else Path(".")
    while not folder.exists() and folder != folder.parent:  # the nearest folder that exists
        folder = folder.parent
    if not folder.is_dir():
        fail(f"cannot write {option} {path}: {folder} is a file, not a folder", EXIT_WRITE_FAILED)
    if not os.access(folder, os.W_OK | os.X_OK) or (path.exists() and not os.access(path, os.W_OK)):
        fail(f"cannot write {option} {path}: permission denied", EXIT_WRITE_FAILED)


def require_complete_episode(log: Path, reader=None) -> None:
    """:func:`require_episodes` for a command that reads the log itself (``view``, ``probe``)."""
    from hacaudit.errors import LogError
    from hacaudit.recording import LogReader

    if not (reader or LogReader(log)).episode_numbers():
        raise LogError(f"{log} has no complete episode")


def require_episodes(report) -> None:
    """A :class:`~hacaudit.errors.LogError` (exit 3) for a log without one complete episode:
    there is nothing to report on, and nothing to gate."""
    from hacaudit.errors import LogError

    m = report.meta
    if m.episodes == 0:
        extra = f" ({m.incomplete_episodes} incomplete: a run killed early?)" if m.incomplete_episodes else ""
        raise LogError(f"{m.path} has no complete episode{extra}")


def write_out(path: Path, text: str) -> None:
    """Write ``text`` to ``path`` whole or not at all (a temporary file, then a rename)."""
    import os
    import tempfile

    tmp = None
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        fd, tmp = tempfile.mkstemp(dir=path.parent if str(path.parent) else ".", prefix=f".{path.name}.")
        with os.fdopen(fd, "w", encoding="utf-8") as f:
            f.write(text)
        umask = os.umask(0)
        os.umask(umask)
        os.chmod(tmp, 0o666 & ~umask)  # as an ordinary new file, not mkstemp's 0600
        os.replace(tmp, path)
    except OSError as e:
        if tmp is not None:
            Path(tmp).unlink(missing_ok=True)
        fail(f"cannot write {path}: {e.strerror or e}", EXIT_WRITE_FAILED)
    say(err, f"wrote {path} ({len(text.encode()) / 1e3:,.0f} kB)")


#: Lines of a text report's details (after its summary) unless ``--full``.
DETAIL_LINES = 120


def print_sections(sections, fmt: Format, title: str, data, path: Path | None = None,
                   html_of=None, summary_first: bool = False, full: bool = True,
                   more: str = "") -> None:
    """The report's sections in ``fmt``: on the terminal, on stdout, or into ``path``.

    ``summary_first``: the first section is the report's summary; in Markdown the others
    go into a collapsed block below it, and on the terminal, unless ``full``, only the
    details that fit in :data:`DETAIL_LINES` lines are printed, the rest named in one
    line that ends with ``more`` (the command that prints all).
    """
    from hacaudit.audit.render.text import to_markdown, to_rich

    text = None
    if fmt is Format.json:
        text = json.dumps(data, allow_nan=False) + "\n"
    elif fmt is Format.markdown:
        if summary_first and len(sections) > 1:
            text = (to_markdown(sections[:1], title) + "\n<details><summary>All figures "
                    f"({len(sections) - 1} sections)</summary>\n\n" + to_markdown(sections[1:]) + "\n</details>\n")
        else:
            text = to_markdown(sections, title) + "\n"
    elif fmt is Format.html:
        text = html_of(data, title)
    if text is None:
        shown, left = (sections, []) if full or not summary_first else _fitting(sections)
        out.print(title, style="bold")
        for r in to_rich(shown):
            out.print(r)
        if left:
            say(out, f"{len(left)} more sections ({', '.join(s.title for s in left)}): {more}")
    elif path is not None:
        write_out(path, text)
    else:
        sys.stdout.write(text)


def _fitting(sections):
    """(the summary and the detail sections that fit in DETAIL_LINES lines at this
    terminal's width, in order; the sections left out)."""
    import io

    from rich.console import Console

    from hacaudit.audit.render.text import to_rich

    def lines(section) -> int:
        probe = Console(file=io.StringIO(), width=out.width, highlight=False, color_system=None)
        for r in to_rich([section]):
            probe.print(r)
        return probe.file.getvalue().count("\n")

    shown, left, used = [sections[0]], [], 0
    for s in sections[1:]:
        n = lines(s)
        if not left and used + n <= DETAIL_LINES:
            shown.append(s)
            used += n
        else:
            left.append(s)
    return shown, left


def selected_episodes(log: Path, episodes: str | None) -> frozenset[int] | None:
    """``--episodes``: the set, checked against the log (none there: exit 2 naming its range)."""
    if episodes is None:
        return None
    from hacaudit.recording import LogReader
    from hacaudit.recording.reader import check_episodes
    from hacaudit.viz.collect import parse_episodes

    selected = parse_episodes(episodes)
    reader = LogReader(log)
    if reader.episode_index() is None:
        return selected  # checked after the report, which reads the log anyway
    missing = check_episodes(reader, selected)
    if missing:
        say(err, f"warning: {len(missing)} selected episodes are not in {log}: "
                 f"{', '.join(map(str, missing[:8]))}{', ...' if len(missing) > 8 else ''}")
    return selected
