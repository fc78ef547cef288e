"""The small campaigns of the tests: the shipped fig2 scenario, cut short, with the
receiver's heading drawn."""

from __future__ import annotations


def heading_campaign(name: str, samples: int, stop_time_s: float,
                     heading_deg: tuple = (80.0, 100.0), seed: int | None = None) -> str:
    """A campaign file's text: ``samples`` cases of fig2 stopped at ``stop_time_s``, the
    receiver's heading drawn uniformly from ``heading_deg`` (with ``seed``, if given)."""
    low, high = heading_deg
    seed_line = "" if seed is None else f"seed = {seed}\n"
    return (f'name = "{name}"\nbase = "fig2"\n{seed_line}samples = {samples}\n'
            f'[set]\n"simulation.stop_time_s" = {float(stop_time_s)!r}\n'
            f'[vary]\n"receiver.heading_deg" = {{ uniform = [{float(low)!r}, {float(high)!r}] }}\n')
