"""Planning: the padded map, the visibility path and the pose-aware approach."""
