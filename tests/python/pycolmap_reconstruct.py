"""Reconstructs a photo folder with pycolmap (SIFT features, exhaustive matching,
incremental mapping, one SIMPLE_RADIAL camera) and writes the largest model as a COLMAP
binary model: python pycolmap_reconstruct.py IMAGES OUT_DIR (the model in OUT_DIR/model)."""
import pathlib
import sys

import pycolmap


def main() -> None:
    images, out = pathlib.Path(sys.argv[1]), pathlib.Path(sys.argv[2])
    out.mkdir(parents=True, exist_ok=True)
    database = out / "database.db"
    reader = pycolmap.ImageReaderOptions()
    reader.camera_model = "SIMPLE_RADIAL"
    pycolmap.extract_features(
        database, images, camera_mode=pycolmap.CameraMode.SINGLE, reader_options=reader
    )
    pycolmap.match_exhaustive(database)
    models = pycolmap.incremental_mapping(database, images, out / "mapper")
    if not models:
        sys.exit(f"pycolmap registered no model from {images}")
    best = max(models.values(), key=lambda m: m.num_reg_images())
    model = out / "model"
    model.mkdir(exist_ok=True)
    best.write_binary(str(model))
    print(f"registered {best.num_reg_images()} images, {best.num_points3D()} points")


if __name__ == "__main__":
    main()
