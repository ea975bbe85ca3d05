"""The fleet simulator's building blocks.

* ``network``: a seeded, sans-I/O model of LCM's multicast publish/subscribe
  (delays, loss, duplicates, reordering, partitions); the caller owns the
  clock and the event queue.
* ``faults``: the ``--faults SPEC`` language of ``dirac sim``, parsed into a
  ``FaultPlan``, and random bounded plans for seed sweeps.
"""
