"""Initialization Mode of a coupled system, as FMI describes it.

Every instance has its parameters set and is in Initialization Mode; then the values
of the connections are passed on in the order the FMUs' declared dependencies give
(``ModelStructure/InitialUnknowns``: which inputs each output's start-time value
depends on; an output without the attribute may depend on every input), so that each
output is read only after every input it depends on has its value; then every
instance leaves Initialization Mode.  Outputs that depend on each other through the
connections (an algebraic loop: the user's own FMUs may make one) are passed on again
and again until none changes by more than :data:`LOOP_TOLERANCE` (relative), or the
system is refused with the loop named.

:func:`plan` makes the order from the connections and each instance's dependencies
(no FMI: tested on its own); :func:`propagate` carries it out through a ``get`` and a
``set`` of the caller's.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Callable, Mapping, Sequence

#: Relative change below which an algebraic loop among initial values has converged:
#: |new - old| <= LOOP_TOLERANCE * max(1, |old|) for every output in the loop.
LOOP_TOLERANCE = 1e-12
#: Passes through a loop before the system is refused.
LOOP_PASSES = 100


class InitializationError(ValueError):
    """The initial values of a system cannot be made consistent: an algebraic loop that
    does not converge.  The message names the loop's connections."""


@dataclass(frozen=True)
class Stage:
    """Outputs whose values are passed on together: one output, or the outputs of an
    algebraic loop (``loop`` True), each with the inputs it feeds."""

    outputs: tuple                  #: "instance.output" names, in connection order
    targets: Mapping[str, tuple]    #: output -> the "instance.input" names it feeds
    loop: bool = False


def dependencies_of(model_description) -> dict:
    """Output name -> frozenset of the input names its value in Initialization Mode
    depends on (None: every input), from an fmpy model description (FMI 2.0
    ``InitialUnknowns``, FMI 3.0 ``InitialUnknown``); an output that is not an initial
    unknown (``initial="exact"``) depends on none, unless the description lists none
    at all."""
    inputs = frozenset(v.name for v in model_description.modelVariables
                       if v.causality == "input")
    unknowns = getattr(model_description, "initialUnknowns", None) or []
    # a description that lists no initial unknowns at all says nothing: every input
    deps = {v.name: frozenset() if unknowns else None
            for v in model_description.modelVariables if v.causality == "output"}
    for unknown in unknowns:
        name = unknown.variable.name
        if name not in deps:
            continue
        if unknown.dependencies is None:
            deps[name] = None
        else:
            deps[name] = frozenset(v.name for v in unknown.dependencies) & inputs
    return deps


def plan(connections: Sequence, dependencies: Mapping[str, Mapping]) -> list[Stage]:
    """The order in which to pass on the initial values of ``connections`` (objects
    with ``source`` and ``target``, "instance.variable"), given ``dependencies``:
    instance -> :func:`dependencies_of`.  Stages in topological order: every output is
    read after the outputs feeding the inputs it depends on; a loop is one stage."""
    targets: dict[str, list] = {}
    for con in connections:
        targets.setdefault(con.source, []).append(con.target)
    sources = list(targets)
    feeds: dict[str, list] = {}     # target input -> its source output
    for con in connections:
        feeds[con.target] = con.source

    def upstream(output: str) -> list:
        """The connected outputs ``output`` depends on, through its instance's inputs."""
        inst, var = output.split(".", 1)
        deps = dependencies.get(inst, {}).get(var, None)
        found = []
        for target, source in feeds.items():
            t_inst, t_var = target.split(".", 1)
            if t_inst == inst and (deps is None or t_var in deps):
                found.append(source)
        return found

    after = {s: [u for u in upstream(s)] for s in sources}
    # Tarjan's strongly connected components: each comes out after every component it
    # depends on, so the order of emission is the topological order wanted
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    on_stack: set = set()
    stages: list[Stage] = []
    counter = [0]

    def visit(node: str) -> None:
        work = [(node, iter(after[node]))]
        index[node] = low[node] = counter[0]
        counter[0] += 1
        stack.append(node)
        on_stack.add(node)
        while work:
            current, children = work[-1]
            advanced = False
            for child in children:
                if child not in index:
                    index[child] = low[child] = counter[0]
                    counter[0] += 1
                    stack.append(child)
                    on_stack.add(child)
                    work.append((child, iter(after[child])))
                    advanced = True
                    break
                if child in on_stack:
                    low[current] = min(low[current], index[child])
            if advanced:
                continue
            work.pop()
            if work:
                parent = work[-1][0]
                low[parent] = min(low[parent], low[current])
            if low[current] == index[current]:
                members = []
                while True:
                    member = stack.pop()
                    on_stack.discard(member)
                    members.append(member)
                    if member == current:
                        break
                ordered = tuple(s for s in sources if s in members)
                loop = len(ordered) > 1 or current in after[current]
                stages.append(Stage(ordered, {s: tuple(targets[s]) for s in ordered}, loop))

    for source in sources:
        if source not in index:
            visit(source)
    return stages


def loop_text(stage: Stage) -> str:
    """The connections of a loop, as a message names them."""
    return ", ".join(f"{s} -> {t}" for s in stage.outputs for t in stage.targets[s])


def propagate(stages: Sequence[Stage], get: Callable[[str], float],
              put: Callable[[str, float], None]) -> None:
    """Pass the initial values on: for each stage in order, ``get(output)`` and
    ``put(input, value)`` for each input it feeds; a loop's stage again until no output
    changed by more than :data:`LOOP_TOLERANCE` (relative) in a pass, else
    :class:`InitializationError` naming the loop."""
    for stage in stages:
        if not stage.loop:
            for output in stage.outputs:
                value = get(output)
                for target in stage.targets[output]:
                    put(target, value)
            continue
        previous = None
        for _ in range(LOOP_PASSES):
            values = []
            for output in stage.outputs:
                value = get(output)
                values.append(value)
                for target in stage.targets[output]:
                    put(target, value)
            if previous is not None and all(
                    abs(v - p) <= LOOP_TOLERANCE * max(1.0, abs(p))
                    for v, p in zip(values, previous)):
                break
            previous = values
        else:
            worst = max(range(len(values)), key=lambda k: abs(values[k] - previous[k])
                        / max(1.0, abs(previous[k])))
            raise InitializationError(
                f"the initial values do not converge in the algebraic loop {loop_text(stage)}"
                f" (after {LOOP_PASSES} passes {stage.outputs[worst]} still changed from "
                f"{previous[worst]!r} to {values[worst]!r}; allowed relative change "
                f"{LOOP_TOLERANCE:g}): break the loop, or declare the FMUs' dependencies "
                f"(ModelStructure/InitialUnknowns) if an output does not depend on the "
                f"input")
