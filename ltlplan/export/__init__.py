"""Writers of what ltlplan hands to other tools: waypoint files and mission files."""
