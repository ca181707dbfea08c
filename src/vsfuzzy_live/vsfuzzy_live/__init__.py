"""The live view (the foxglove_bridge role): a run served over the Foxglove WebSocket protocol."""
