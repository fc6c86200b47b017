"""Dynamic scene adaptation (method steps 11-13): obsolete-voxel removal, the local memory
update with re-identification of moved objects, held objects, and the change report."""
