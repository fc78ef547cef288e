"""The FMU's ``sources/`` folder as FMI describes it, so that a tool can compile the
binary from it (fmpy's ``compile`` command, ``fmpy.build.build_platform_binary``).

FMI 2.0 lists the C files to compile in ``<SourceFiles>`` inside ``<CoSimulation>`` of
the model description (section 2.2.8); FMI 3.0 in ``sources/buildDescription.xml``
(section 2.5).  The files are the project's FMU binary (``fmus/native/``): they compile
on their own with any C11 compiler (the headers are beside them; ``dlopen`` and the
threads are the C library's own from glibc 2.34 on, older ones link ``-ldl
-lpthread``).  A binary compiled so runs the FMU's Python from ``resources/`` as the
shipped one does.  Self-contained FMUs carry no ``sources/`` (their Python runtime is
this platform's only): :func:`without_fmi2_listing` takes the listing out.
"""

from __future__ import annotations

import re
from typing import Iterable
from xml.sax.saxutils import quoteattr

#: The C standard the sources are written to (``_Alignas``).
LANGUAGE = "C11"

_LISTING = re.compile(rb"\n?[ \t]*<SourceFiles>.*?</SourceFiles>", re.S)


def with_fmi2_listing(xml: bytes, sources: Iterable[str]) -> bytes:
    """An FMI 2.0 model description with ``<SourceFiles>`` (the C files ``sources``)
    as the first element of ``<CoSimulation>``; nothing else of it changes."""
    files = "".join(f'\n      <File name={quoteattr(name)} />' for name in sources)
    listing = f"\n    <SourceFiles>{files}\n    </SourceFiles>".encode()
    empty = re.search(rb"<CoSimulation\b([^>]*?)\s*/>", xml)
    if empty:
        return (xml[:empty.start()] + b"<CoSimulation" + empty.group(1) + b">" + listing
                + b"\n  </CoSimulation>" + xml[empty.end():])
    opened = re.search(rb"<CoSimulation\b[^>]*>", xml)
    if not opened:
        raise ValueError("the model description has no <CoSimulation> element")
    return xml[:opened.end()] + listing + xml[opened.end():]


def without_fmi2_listing(xml: bytes) -> bytes:
    """The model description without its ``<SourceFiles>``."""
    return _LISTING.sub(b"", xml, count=1)


def build_description(model_identifier: str, sources: Iterable[str]) -> bytes:
    """FMI 3.0's ``sources/buildDescription.xml`` for the C files ``sources``."""
    files = "".join(f'\n      <SourceFile name={quoteattr(name)} />' for name in sources)
    return (f'<?xml version="1.0" encoding="UTF-8"?>\n'
            f'<fmiBuildDescription fmiVersion="3.0">\n'
            f'  <BuildConfiguration modelIdentifier={quoteattr(model_identifier)}>\n'
            f'    <SourceFileSet language="{LANGUAGE}">{files}\n'
            f'    </SourceFileSet>\n'
            f'  </BuildConfiguration>\n'
            f'</fmiBuildDescription>\n').encode()
