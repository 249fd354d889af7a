"""The hardware-in-the-loop harness, in sub-packages in the order of the loop.

Each sub-package imports only from those before it in :data:`LOOP` (and
from itself, :mod:`covwire` and third-party packages), never from one after
it; tests/test_imports.py checks this on the source.

* ``problem``: what the firmware and the reference both solve (Algorithm 1's
  parameters and limits, the Q-formats shared with the firmware)
* ``reference``: the float64 references of Algorithms 1 and 2
* ``bindings``: ctypes bindings of the firmware's host library
* ``world``: the bodies (SwarmBot unicycles, quad-rotors)
* ``sensors``: what the world looks like to a robot (camera, Vicon, IR, light)
* ``boards``: the boards on a robot's CAN bus (SwarmBot frames, flight controller)
* ``links``: a node's radio pty and CAN bus
* ``scenarios``: the scenario files and the node parameters they set
* ``lockstep``: the exchange with the node processes, their supervision, the
  ground-station bridge
* ``shadow``: every node step re-run by the reference
* ``analysis``: closed-loop runs without nodes, metrics, figures, run records
* ``campaigns``: many runs as one job (campaign files, one task, the results)

The programs come last and may use everything: ``python -m hil.hil_run``
(SwarmBot HIL), ``python -m hil.hil_quad`` (quad-rotor HIL),
``python -m hil.demo`` (the firmware core beside the reference),
``python -m hil.campaign`` (a campaign on Dask) and ``python -m
hil.halpha_run`` (Chapter 3's controllers on the reference).
"""

LOOP: tuple[str, ...] = (
    "problem",
    "reference",
    "bindings",
    "world",
    "sensors",
    "boards",
    "links",
    "scenarios",
    "lockstep",
    "shadow",
    "analysis",
    "campaigns",
)
PROGRAMS: tuple[str, ...] = ("hil_run", "hil_quad", "demo", "campaign", "halpha_run")
