"""LeafSystems of intentsim, one per module, each over a pure-numpy core."""
