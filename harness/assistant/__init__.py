"""The capture assistant: frame indicators (:mod:`~harness.assistant.indicators`), the session
that keeps keyframes (:mod:`~harness.assistant.session`) and its live page
(:mod:`~harness.assistant.liveview`).

Layer 10: imports everything below it.
"""
