"""The contact laws, one module each, registered here by name (``Scene(contact=NAME)``).

A law module holds what the law needs everywhere: the material fields it requires, its mixing
rule into the pair table, its damping factor, its normal and tangential stiffness at an overlap
(time step, servo gains), the collision and resting estimates of the safety report and the elastic
energy share of the equilibrium criterion: NumPy only (the host layer). Its elastic force as a
Warp function sits with the other Warp laws (``warpdem.contact.laws.ELASTIC``, by name). Adding a
law: a module like ``linear.py`` exposing ``LAW`` (an object with the same attributes), one line in
``LAWS``, and its elastic function in ``ELASTIC`` (docs/architecture.md, "Adding things")."""

from warpdem.contact.law import hertz_mindlin, linear

LAWS = {law.name: law for law in (hertz_mindlin.LAW, linear.LAW)}


def law_of(name: str):
    """The registered law called ``name`` (Scene validates the name before)."""
    return LAWS[name]
