"""The real G1 and the tools around it: DDS bridge, bring-up, safety, the web viewer."""
