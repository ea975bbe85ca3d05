"""Real processes: one sans-I/O machine per OS process over a Transport.

``loop.Runtime`` drives any machine (a robot's Node, the job controller,
the world's HAL server) in real time; ``agent``, ``world`` and ``jobs``
are the ``dirac-agent``, ``dirac-world`` and ``dirac-jobs`` programs;
``launcher`` starts them all (``dirac launch``), ``netns`` isolates them.
"""
