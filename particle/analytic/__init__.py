"""Analytic references the solvers are judged against: the simply supported beam's modal series
(`series`), the residual displacement of an elasto-plastic beam (`residual`), and the Timoshenko beam that
a particle lattice is (`lattice_beam`). No solver imports them."""
