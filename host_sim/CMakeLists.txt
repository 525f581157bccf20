# Host-side plant simulator (added with the plant work).
