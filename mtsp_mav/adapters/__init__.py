"""What touches the world around the core: MAVLink links, files, the journal, SITL processes, fleets."""
