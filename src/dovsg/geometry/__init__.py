"""Pure geometry: camera models, rigid transforms, voxel hashing, floor alignment."""
