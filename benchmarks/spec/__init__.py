"""What a run is: ``BenchConfig`` and ``TrainConfig`` (one pydantic schema each, validated on
load) and the scenarios a config freezes (``scenarios.py``). It knows nothing of how a run is
done or reported; every other room reads it."""
