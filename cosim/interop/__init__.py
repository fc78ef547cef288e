"""Interoperability with other FMI tools: the system as an SSP 1.0 archive (:mod:`.ssp`),
run in Ecos (:mod:`.ecos`), or as one container FMU (:mod:`.container`)."""
