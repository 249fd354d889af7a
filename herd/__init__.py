"""Chapter 7: a herd model identified from GPS tracks (Algorithms 3-5), in float.

Modules, in the order data flows through them:

* ``model``: the herd model (7.1)-(7.6) and its JSON form (identified.json,
  truth.json)
* ``simulate``: iterating (7.1) forward (the synthetic herd, Algorithm 5)
* ``synthetic``: the synthetic herd's true parameters (documented choices)
* ``geodesy``: WGS84 <-> local East-North metres
* ``tracks``: one animal's fixes and the checks every reader applies
  (``tracks_csv``, ``tracks_nmea``: the readers; ``tracks_write``: writers)
* ``resample``: the common 1 Hz clock (linear interpolation, Sec. 7.5.1)
* ``basis``: the Gaussian grid over a track and its pruning (Sec. 7.5.1)
* ``regressors``: Phi_i and Y_i of (7.13)-(7.15)
* ``identify_batch``: Algorithm 3, (7.16)-(7.17)
* ``identify_rls``: Algorithm 4, (7.18)-(7.20)
* ``whiteness``: the whiteness test (7.21)
* ``identifiability``: conditioning of Phi^T Phi and the social / environment split
* ``figures``: Figs. 7-6 to 7-12
* ``sim``: make herd-sim (the synthetic herd written as tracks and truth)
* ``identify``: make herd-id (read, frame, clock, Algorithms 3 and 4,
  whiteness, identifiability, summary and figures)
* ``synth``: make herd-synth (Algorithm 5)
* ``cli``: ``python -m herd sim|id|synth``

East-North inside, metres and seconds; the force terms of (7.1) are
velocity increments per step (m/s per step of dt), as in (7.11).
"""
