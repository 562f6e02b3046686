"""The inkjet printhead case study (seed chapter 10): the first open, parametric
printhead benchmark — its physical numbers are documented in
:class:`inkjet.simulator.HeadParameters`, most of them assumed (no public printhead
data exists).

- :mod:`inkjet.simulator` — the symbolic CasADi channel-array simulator (direct
  dynamics, refill, cross-talk, drop model), :class:`~inkjet.simulator.Printhead`;
- :mod:`inkjet.pulse` — the trapezoidal pulse parametrisation ζ of Fig. 10.7 and
  its physical bounds;
- :mod:`inkjet.identification` — identification of G_d and G_c over the DoD range
  (10.2); :mod:`inkjet.model_set` — their first resonances and the model set D_DoD;
- :mod:`inkjet.design` — robust and nominal pulse design by IPOPT (10.4);
- :mod:`inkjet.evaluation`, :mod:`inkjet.plots` — DoD curves, printed bitmap,
  figures; :mod:`inkjet.main` — the chapter's reproduction and the demo step.

``inkjet`` imports :mod:`casadi_oed`, never :mod:`crystallization`.
"""
