"""``cases.csv``: one row per finished case, appended and flushed as it arrives.

A campaign started again on the same folder runs only the cases without a row; what a
killed process or an edit left damaged is repaired where no row is lost (see
:meth:`CasesFile.read`), else refused with what to do.
"""

from __future__ import annotations

import csv
import io
import os
from pathlib import Path

from ..report import SUMMARY_FIELDS, atomic_file
from .campaign import Campaign, CampaignError

#: receiver start relative to the tanker's start, for the map
START_FIELDS = ("start_north_of_tanker_ft", "start_east_of_tanker_ft")
#: how each case ran: CPU seconds the case took in its worker, and which worker
RUN_FIELDS = ("cpu_time_s", "worker")
#: the fields that differ between two runs of the same case
TIMING_FIELDS = ("wall_time_s", "real_time_factor", *RUN_FIELDS)


def columns(campaign: Campaign) -> list[str]:
    """cases.csv header: case index, the varied keys, start, summary, run fields."""
    return ["case", *campaign.keys, *START_FIELDS, *SUMMARY_FIELDS, *RUN_FIELDS]


def format_cell(v) -> str:
    if v is None:
        return ""
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, float):
        return repr(v)
    return str(v)


def parse_cell(text: str):
    """A cases.csv cell back to a value: '' -> None, true/false, int, float, str."""
    if text == "":
        return None
    if text in ("true", "false"):
        return text == "true"
    try:
        return int(text)
    except ValueError:
        pass
    try:
        return float(text)
    except ValueError:
        return text


def _cells(line: str) -> list[str] | None:
    try:
        return next(csv.reader([line]), [])
    except csv.Error:   # a field over the csv module's limit, and the like
        return None


class CasesFile:
    """``cases.csv``: one line per finished case, appended and flushed at once."""

    def __init__(self, path: Path, header: list[str]):
        self.path = Path(path)
        self.header = header
        self.notes: list[str] = []   #: what :meth:`read` repaired, for the user

    def _row(self, line: str) -> dict | None:
        """The row of a complete line, or None if it is not one of this header's."""
        cells = _cells(line)
        if cells is None or len(cells) != len(self.header):
            return None
        row = {k: parse_cell(c) for k, c in zip(self.header, cells)}
        return row if type(row["case"]) is int else None

    def read(self) -> dict[int, dict]:
        """Rows by case index, the file repaired where it can be without losing a row:

        - a torn last line (the process was killed while writing it) is dropped, and
          so is a line of the wrong width (its case runs again);
        - a torn header (killed while writing the first line) is written again, also
          when rows were appended after it (by earlier versions), which are kept;
        - a case's row found twice is kept once if the two agree but for the timing
          fields; if they disagree the file is refused (the user picks one).

        A file that is not this campaign's cases file is refused (CampaignError).  When
        more than the torn last line or duplicates was dropped, the file as it was is
        kept beside it (``cases.csv.before-repair``)."""
        self.notes = []
        if not self.path.exists():
            return {}
        fix = "use another --out, or move the file away to run every case again"
        try:
            original = self.path.read_bytes().decode("utf-8")
        except UnicodeDecodeError as exc:
            raise CampaignError(f"{self.path} is not a cases file (byte {exc.start} is not "
                                f"UTF-8 text); {fix}") from None
        except OSError as exc:
            raise CampaignError(f"{self.path} is not a readable cases file "
                                f"({exc.strerror or exc}); {fix}") from None
        *lines, tail = original.split("\n")   # tail: a torn last line, or ""
        lines = [line + "\n" for line in lines]
        head = self._line(self.header)
        if not lines:
            if tail and not head.startswith(tail):
                raise self._foreign(tail, fix)
            if tail:
                self.path.unlink()       # a torn header and nothing else: open() writes it
                self.notes.append(f"{self.path}: its header was torn (a killed sweep); "
                                  f"written again")
            return {}
        rows, seen, keep = {}, {}, [head]
        damaged, duplicates = [], 0
        body = lines[1:]
        if _cells(lines[0]) != self.header:
            first = self._torn_header(lines[0])
            if first is False:
                raise self._foreign(lines[0], fix)
            damaged.append(1)       # the header: written again
            if first is not None:   # a row appended after the torn header: kept
                body = [first] + body
        for n, line in enumerate(body, start=2):
            row = self._row(line)
            if row is None:
                damaged.append(n)
                continue
            i = row["case"]
            if i in rows:
                differ = [k for k in self.header
                          if k not in TIMING_FIELDS and rows[i][k] != row[k]
                          and not (rows[i][k] != rows[i][k] and row[k] != row[k])]  # nan
                if differ:
                    raise CampaignError(
                        f"{self.path} has two different rows for case {i} (lines {seen[i]} "
                        f"and {n}, differing in {', '.join(differ[:3])}); delete the wrong "
                        f"line, or {fix}")
                duplicates += 1
                continue
            rows[i], seen[i] = row, n
            keep.append(line)
        if duplicates:
            self.notes.append(f"{self.path}: {duplicates} duplicated row(s) (the same case "
                              f"with the same result) kept once")
        if damaged:
            backup = self.path.with_name(self.path.name + ".before-repair")
            with atomic_file(backup, encoding="utf-8", newline="") as fh:
                fh.write(original)
            self.notes.append(
                f"{self.path}: {len(damaged)} damaged line(s) dropped (line "
                f"{', '.join(map(str, damaged[:5]))}{', ...' if len(damaged) > 5 else ''})"
                + (", the header written again" if damaged[0] == 1 else "")
                + f"; their cases run again (the file as it was: {backup})")
        text = "".join(keep)
        if text != original:
            with atomic_file(self.path, encoding="utf-8", newline="") as fh:
                fh.write(text)
                fh.flush()
                os.fsync(fh.fileno())
        return rows

    def _torn_header(self, line: str):
        """A first line that is not the header: None if it is the start of the header
        (torn), the row after it if a row was appended to a torn header, False if it
        is no part of this header (another file)."""
        head = self._line(self.header).rstrip("\n")
        k = 0
        while k < min(len(head), len(line)) and line[k] == head[k]:
            k += 1
        if k == 0:
            return False
        for j in range(k, 0, -1):   # the longest torn header followed by a whole row
            if self._row(line[j:]) is not None:
                return line[j:]
        return None if k == len(line.rstrip("\n")) else False

    def _foreign(self, line: str, fix: str) -> CampaignError:
        shown = line.rstrip("\n")
        shown = repr(shown[:120] + ("..." if len(shown) > 120 else ""))
        return CampaignError(f"{self.path} is not this campaign's cases file (its first "
                             f"line, {shown}, is not the header 'case,...' of this "
                             f"campaign's columns); {fix}")

    def open(self):
        """The file for appending rows; a new file gets its header first, written
        under a temporary name and renamed (it is never torn)."""
        if not self.path.exists() or self.path.stat().st_size == 0:
            with atomic_file(self.path, encoding="utf-8", newline="") as fh:
                fh.write(self._line(self.header))
                fh.flush()
                os.fsync(fh.fileno())
        return open(self.path, "a", encoding="utf-8", newline="")

    def _line(self, cells) -> str:
        buf = io.StringIO()
        csv.writer(buf, lineterminator="\n").writerow(cells)
        return buf.getvalue()

    def append(self, fh, row: dict) -> None:
        fh.write(self._line([format_cell(row.get(k)) for k in self.header]))
        fh.flush()
        os.fsync(fh.fileno())
