"""``cases.csv``: one row per finished case, appended and flushed as it arrives.

A campaign started again on the same folder runs only the cases without a row; a torn
last line (a killed process) is dropped.
"""

from __future__ import annotations

import csv
import io
import os
from pathlib import Path

from ..report import SUMMARY_FIELDS
from .campaign import Campaign, CampaignError

#: receiver start relative to the tanker's start, for the map
START_FIELDS = ("start_north_of_tanker_ft", "start_east_of_tanker_ft")
#: how each case ran: CPU seconds the case took in its worker, and which worker
RUN_FIELDS = ("cpu_time_s", "worker")



def columns(campaign: Campaign) -> list[str]:
    """cases.csv header: case index, the varied keys, start, summary, run fields."""
    return ["case", *campaign.keys, *START_FIELDS, *SUMMARY_FIELDS, *RUN_FIELDS]


def _cell(v) -> str:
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


class CasesFile:
    """``cases.csv``: one line per finished case, appended and flushed at once."""

    def __init__(self, path: Path, header: list[str]):
        self.path = Path(path)
        self.header = header

    def read(self) -> dict[int, dict]:
        """Rows by case index.  A torn last line (the process was killed while
        writing it) is dropped from the file; so is a line of the wrong width."""
        if not self.path.exists():
            return {}
        try:
            text = original = self.path.read_text(encoding="utf-8")
        except (OSError, UnicodeDecodeError) as exc:
            raise CampaignError(f"{self.path} is not a readable cases file ({exc}); use "
                                f"another --out") from None
        if text and not text.endswith("\n"):
            text = text[: text.rfind("\n") + 1]
        lines = text.splitlines(keepends=True)
        if not lines:
            return {}
        header = next(csv.reader([lines[0]]))
        if header != self.header:
            raise CampaignError(
                f"{self.path} has other columns than this campaign's; use another --out "
                f"(its columns: {', '.join(header)})")
        rows, keep = {}, [lines[0]]
        for line in lines[1:]:
            cells = next(csv.reader([line]), [])
            if len(cells) != len(header):
                continue
            row = {k: parse_cell(c) for k, c in zip(header, cells)}
            if not isinstance(row["case"], int):
                continue
            rows[row["case"]] = row
            keep.append(line)
        if "".join(keep) != original:
            self.path.write_text("".join(keep))
        return rows

    def open(self):
        new = not self.path.exists() or self.path.stat().st_size == 0
        fh = open(self.path, "a", newline="")
        if new:
            fh.write(self._line(self.header))
            fh.flush()
        return fh

    def _line(self, cells) -> str:
        buf = io.StringIO()
        csv.writer(buf, lineterminator="\n").writerow(cells)
        return buf.getvalue()

    def append(self, fh, row: dict) -> None:
        fh.write(self._line([_cell(row.get(k)) for k in self.header]))
        fh.flush()
        os.fsync(fh.fileno())
