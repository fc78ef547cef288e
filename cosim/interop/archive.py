"""Reading an archive made elsewhere (an SSP, the FMUs inside it): every size bounded
before and while reading, XML parsed with DTDs and entities refused.

A zip archive's directory says how many members it has and how large each one is
unpacked; :func:`check_directory` checks both against limits before anything is
read.  :func:`read_member` and :func:`extract_member` then count the bytes as they
are unpacked, in chunks, and stop at the member's declared size or the limit,
whichever is smaller: a member whose header lies about its size is refused at that
point, never held in memory or written out in full.  Anything that keeps a member
from being read (a bad checksum, truncated or corrupt data, encryption, a compression
method zipfile lacks) is the caller's error with the member's name.

:func:`parse_xml` refuses a document type declaration (``<!DOCTYPE``, ``<!ENTITY``):
without one no entity can be defined, so none can be expanded (no "billion laughs")
or point at a file.  The parse itself is lxml's, without network access, DTD loading
or entity resolution.

Every function takes ``error``, the exception class to raise (its message names the
file, the member and the limit), so that each reader reports in its own terms.
"""

from __future__ import annotations

import zipfile
import zlib
from pathlib import Path

#: Most members an archive may have (an SSP holds a few FMUs and parameter files).
MAX_MEMBERS = 1_000
#: Most members of an FMU inside it (its binaries, resources, sources).
MAX_FMU_MEMBERS = 10_000
#: Largest member, unpacked, bytes (an FMU inside an SSP, a file inside an FMU).
MAX_MEMBER_BYTES = 512 * 1024 * 1024
#: Largest sum of the members, unpacked, bytes (of an SSP, and of an FMU in it).
MAX_TOTAL_BYTES = 1024 * 1024 * 1024
#: Largest XML file read (SystemStructure.ssd, a parameter file), bytes; the project's
#: exported SSD has about 27 kB.
MAX_XML_BYTES = 16 * 1024 * 1024

_CHUNK = 1024 * 1024
#: What zipfile raises for a member it cannot unpack.
_UNREADABLE = (zipfile.BadZipFile, zlib.error, EOFError, NotImplementedError, RuntimeError,
               ValueError)


def _size(n: int) -> str:
    return f"{n:,} bytes"


def check_directory(zf: zipfile.ZipFile, where: str, error, max_members: int = MAX_MEMBERS,
                    max_member: int = MAX_MEMBER_BYTES,
                    max_total: int = MAX_TOTAL_BYTES) -> None:
    """The member count and the declared sizes of ``zf`` within the limits."""
    infos = zf.infolist()
    if len(infos) > max_members:
        raise error(f"{where}: {len(infos):,} members, more than the {max_members:,} "
                    f"allowed")
    total = 0
    for info in infos:
        if info.file_size > max_member:
            raise error(f"{where}: member {info.filename} unpacks to "
                        f"{_size(info.file_size)}, more than the {_size(max_member)} "
                        f"allowed for one member")
        total += info.file_size
    if total > max_total:
        raise error(f"{where}: its members unpack to {_size(total)}, more than the "
                    f"{_size(max_total)} allowed")


def _chunks(zf: zipfile.ZipFile, name: str, limit: int, where: str, error):
    """The unpacked bytes of member ``name``, chunk by chunk, never more than its
    declared size or ``limit``."""
    info = zf.getinfo(name)
    if info.file_size > limit:
        raise error(f"{where}: {name} unpacks to {_size(info.file_size)}, more than the "
                    f"{_size(limit)} allowed")
    cap = info.file_size
    n = 0
    try:
        with zf.open(info) as fh:
            while True:
                chunk = fh.read(min(_CHUNK, cap - n + 1))
                if not chunk:
                    break
                n += len(chunk)
                if n > cap:
                    raise error(f"{where}: {name} unpacks to more than its declared "
                                f"{_size(cap)}; refused")
                yield chunk
    except _UNREADABLE as exc:
        if isinstance(exc, error):
            raise
        raise error(f"{where}: {name} cannot be unpacked ({' '.join(str(exc).split())})"
                    ) from None


def read_member(zf: zipfile.ZipFile, name: str, limit: int, where: str, error) -> bytes:
    """Member ``name`` of ``zf``, at most ``limit`` bytes unpacked."""
    return b"".join(_chunks(zf, name, limit, where, error))


def extract_member(zf: zipfile.ZipFile, name: str, target: Path, limit: int, where: str,
                   error) -> Path:
    """Member ``name`` of ``zf`` written to ``target`` (at most ``limit`` bytes
    unpacked); nothing is left at ``target`` if it is refused."""
    target = Path(target)
    try:
        with open(target, "wb") as out:
            for chunk in _chunks(zf, name, limit, where, error):
                out.write(chunk)
    except BaseException:
        target.unlink(missing_ok=True)
        raise
    return target


def parse_xml(data: bytes, where: str, error):
    """``data`` parsed by lxml (its root element), with a document type declaration
    (DTD, entity definitions) refused."""
    from lxml import etree

    refused = (f"{where}: has a document type declaration (<!DOCTYPE or <!ENTITY); DTDs "
               f"and entities are refused (SSP and FMI files need none)")
    if b"<!DOCTYPE" in data or b"<!ENTITY" in data:
        raise error(refused)
    parser = etree.XMLParser(resolve_entities=False, no_network=True, load_dtd=False,
                             dtd_validation=False, huge_tree=False)
    try:
        root = etree.fromstring(data, parser=parser)
    except (etree.XMLSyntaxError, ValueError) as exc:
        text = getattr(exc, "msg", None) or str(exc)      # lxml's, without "(<string>...)"
        raise error(f"{where}: not well-formed XML ({' '.join(text.split())})") from None
    if root.getroottree().docinfo.doctype:      # declared in another encoding
        raise error(refused)
    return root
