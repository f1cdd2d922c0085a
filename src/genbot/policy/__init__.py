"""Stage two's model: URMA, the embodiment-aware cross-robot policy (`urma`), its sizes (`config`,
torch-free), the student wrapper (`student`) and the ONNX export (`export`)."""
