"""Tiny random-weight checkpoints of every supported model family, written with ``save_pretrained``.

No weights can be downloaded on the project's machines, so tests and ``dovsg bench perception``
build these from configs (hidden sizes of 8-64, 32-64 px inputs) together with tokenizers made
from vocabulary files written here, then load them through the same code path a user's real
checkpoint takes. Random weights give random boxes and features; only shapes, ranges and the
plumbing are meaningful.
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

FAMILIES = ("grounding-dino", "owlv2", "sam", "sam2", "clip", "siglip")

# Characters every tiny tokenizer can spell, so any class name tokenises without [UNK].
_CHARS = list("abcdefghijklmnopqrstuvwxyz0123456789-'/")


def _seed(seed: int) -> None:
    import torch

    torch.manual_seed(seed)


def _bert_tokenizer(out: Path, words: list[str]) -> Any:
    """A WordPiece tokenizer from a vocab.txt: specials, punctuation, words, then letters."""
    from transformers import BertTokenizer

    specials = ["[PAD]", "[UNK]", "[CLS]", "[SEP]", "[MASK]"]
    pieces = [".", ","] + _CHARS + [f"##{c}" for c in _CHARS]
    vocab = list(dict.fromkeys(specials + pieces + words))
    out.mkdir(parents=True, exist_ok=True)
    vocab_file = out / "vocab.txt"
    vocab_file.write_text("\n".join(vocab) + "\n", encoding="utf-8")
    return BertTokenizer(vocab=str(vocab_file), do_lower_case=True)


def _clip_tokenizer(out: Path) -> Any:
    """A character-level byte-BPE tokenizer (vocab.json, empty merges) in CLIP's format."""
    from transformers import CLIPTokenizer

    # OWL treats queries whose first id is 0 as padding, so specials go last.
    vocab: dict[str, int] = {}
    for c in [*_CHARS, ".", ","]:
        vocab.setdefault(c, len(vocab))
        vocab.setdefault(c + "</w>", len(vocab))
    vocab["<|startoftext|>"] = len(vocab)
    vocab["<|endoftext|>"] = len(vocab)
    out.mkdir(parents=True, exist_ok=True)
    (out / "vocab.json").write_text(json.dumps(vocab), encoding="utf-8")
    (out / "merges.txt").write_text("#version: 0.2\n", encoding="utf-8")
    return CLIPTokenizer(vocab=str(out / "vocab.json"), merges=str(out / "merges.txt"))


def _wordlevel_tokenizer(out: Path, words: list[str]) -> Any:
    """SigLIP's real tokenizer is SentencePiece; a word-level stand-in keeps the test offline."""
    from tokenizers import Tokenizer, models, pre_tokenizers
    from transformers import PreTrainedTokenizerFast

    vocab = {w: i for i, w in enumerate(dict.fromkeys(["<pad>", "<unk>", "</s>", ".", *words]))}
    tok = Tokenizer(models.WordLevel(vocab=vocab, unk_token="<unk>"))
    tok.pre_tokenizer = pre_tokenizers.Whitespace()
    return PreTrainedTokenizerFast(
        tokenizer_object=tok, pad_token="<pad>", unk_token="<unk>", eos_token="</s>"
    )


def _words(vocabulary: list[str]) -> list[str]:
    words = {w for phrase in vocabulary for w in phrase.lower().split()}
    return sorted(words | {"a", "photo", "of", "the", "an"})


def build_tiny(
    family: str, out: str | Path, *, vocabulary: list[str], seed: int = 0, full: bool = False
) -> Path:
    """Write a random-weight checkpoint (model + processor files) of ``family`` to ``out``.

    ``full`` uses the architecture of the published base checkpoints (transformers' default
    configs: Grounding DINO-T, OWLv2-B/16 at 960 px, SAM ViT-B, SAM2 Hiera-T, CLIP ViT-B/32,
    SigLIP B/16-224) instead of the tiny one: hundreds of MB, for timing real-size models.
    """
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    _seed(seed)
    builders = _FULL if full else _TINY
    builder = builders.get(family)
    if builder is None:
        raise ValueError(f"unknown model family {family!r} (known: {', '.join(FAMILIES)})")
    builder(out, _words(vocabulary))
    return out


def _grounding_dino(out: Path, words: list[str]) -> None:
    from transformers import (
        BertConfig,
        GroundingDinoConfig,
        GroundingDinoForObjectDetection,
        GroundingDinoImageProcessor,
        GroundingDinoProcessor,
        SwinConfig,
    )

    tokenizer = _bert_tokenizer(out / "_vocab", words)
    swin: dict[str, Any] = {
        "image_size": 64,
        "patch_size": 4,
        "embed_dim": 8,
        "depths": [1, 1, 1, 1],
        "num_heads": [1, 1, 1, 1],
        "window_size": 4,
        "out_features": ["stage2", "stage3", "stage4"],
        "out_indices": [2, 3, 4],
    }
    backbone = SwinConfig(**swin)
    text = BertConfig(
        vocab_size=len(tokenizer),
        hidden_size=16,
        num_hidden_layers=1,
        num_attention_heads=2,
        intermediate_size=32,
        max_position_embeddings=256,
    )
    config = GroundingDinoConfig(
        backbone_config=backbone,
        text_config=text,
        d_model=32,
        encoder_layers=1,
        decoder_layers=2,  # the tied box heads need at least two
        encoder_attention_heads=2,
        decoder_attention_heads=2,
        encoder_ffn_dim=32,
        decoder_ffn_dim=32,
        num_queries=20,
        num_feature_levels=4,
        encoder_n_points=2,
        decoder_n_points=2,
        fusion_dropout=0.0,
        max_text_len=256,
    )
    GroundingDinoForObjectDetection(config).eval().save_pretrained(out)
    image_processor = GroundingDinoImageProcessor(size={"shortest_edge": 64, "longest_edge": 96})
    GroundingDinoProcessor(image_processor=image_processor, tokenizer=tokenizer).save_pretrained(
        out
    )


def _owlv2(out: Path, words: list[str]) -> None:
    from transformers import (
        Owlv2Config,
        Owlv2ForObjectDetection,
        Owlv2ImageProcessor,
        Owlv2Processor,
    )

    tokenizer = _clip_tokenizer(out / "_vocab")
    config = Owlv2Config(
        text_config={
            "vocab_size": len(tokenizer),
            "hidden_size": 16,
            "intermediate_size": 32,
            "num_hidden_layers": 1,
            "num_attention_heads": 2,
            "max_position_embeddings": 16,
            "bos_token_id": tokenizer.bos_token_id,
            "eos_token_id": tokenizer.eos_token_id,
            "pad_token_id": tokenizer.pad_token_id,
        },
        vision_config={
            "hidden_size": 16,
            "intermediate_size": 32,
            "num_hidden_layers": 1,
            "num_attention_heads": 2,
            "image_size": 64,
            "patch_size": 16,
        },
        projection_dim=16,
    )
    Owlv2ForObjectDetection(config).eval().save_pretrained(out)
    tokenizer.model_max_length = 16
    image_processor = Owlv2ImageProcessor(size={"height": 64, "width": 64})
    Owlv2Processor(image_processor=image_processor, tokenizer=tokenizer).save_pretrained(out)


def _sam(out: Path, words: list[str]) -> None:
    from transformers import SamConfig, SamImageProcessor, SamModel, SamProcessor

    config = SamConfig(
        vision_config={
            "hidden_size": 16,
            "output_channels": 16,
            "num_hidden_layers": 2,
            "num_attention_heads": 2,
            "image_size": 64,
            "patch_size": 16,
            "window_size": 2,
            "global_attn_indexes": [1],
            "mlp_dim": 32,
            "num_pos_feats": 8,
        },
        prompt_encoder_config={"hidden_size": 16, "image_size": 64, "patch_size": 16},
        mask_decoder_config={
            "hidden_size": 16,
            "mlp_dim": 32,
            "num_attention_heads": 2,
            "iou_head_hidden_dim": 16,
        },
    )
    SamModel(config).eval().save_pretrained(out)
    image_processor = SamImageProcessor(
        size={"longest_edge": 64}, pad_size={"height": 64, "width": 64}
    )
    SamProcessor(image_processor=image_processor).save_pretrained(out)


def _sam2(out: Path, words: list[str]) -> None:
    from transformers import Sam2Config, Sam2Model

    dims = [8, 16, 32, 64]
    config = Sam2Config(
        vision_config={
            "backbone_config": {
                "model_type": "sam2_hiera_det_model",
                "image_size": [64, 64],
                "hidden_size": dims[0],
                "embed_dim_per_stage": dims,
                "blocks_per_stage": [1, 1, 2, 1],
                "num_attention_heads_per_stage": [1, 1, 1, 1],
                "window_size_per_stage": [4, 4, 2, 2],
                # a global block must not be a stage's first (pooling) block
                "global_attention_blocks": [3],
                "window_positional_embedding_background_size": [2, 2],
            },
            "backbone_channel_list": dims[::-1],
            "backbone_feature_sizes": [[16, 16], [8, 8], [4, 4]],
            "fpn_hidden_size": 32,
        },
        prompt_encoder_config={"hidden_size": 32, "image_size": 64, "patch_size": 16},
        mask_decoder_config={
            "hidden_size": 32,
            "mlp_dim": 64,
            "num_attention_heads": 2,
            "iou_head_hidden_dim": 32,
        },
    )
    Sam2Model(config).eval().save_pretrained(out)
    # Sam2Processor needs torchvision; our back end reads these two fields itself.
    (out / "preprocessor_config.json").write_text(
        json.dumps(
            {
                "image_processor_type": "Sam2ImageProcessorFast",
                "size": {"height": 64, "width": 64},
                "image_mean": [0.485, 0.456, 0.406],
                "image_std": [0.229, 0.224, 0.225],
            }
        ),
        encoding="utf-8",
    )


def _clip(out: Path, words: list[str]) -> None:
    from transformers import CLIPConfig, CLIPImageProcessor, CLIPModel, CLIPProcessor

    tokenizer = _clip_tokenizer(out / "_vocab")
    config = CLIPConfig(
        text_config={
            "vocab_size": len(tokenizer),
            "hidden_size": 16,
            "intermediate_size": 32,
            "num_hidden_layers": 1,
            "num_attention_heads": 2,
            "max_position_embeddings": 77,
            "bos_token_id": tokenizer.bos_token_id,
            "eos_token_id": tokenizer.eos_token_id,
            "pad_token_id": tokenizer.pad_token_id,
        },
        vision_config={
            "hidden_size": 16,
            "intermediate_size": 32,
            "num_hidden_layers": 1,
            "num_attention_heads": 2,
            "image_size": 32,
            "patch_size": 8,
        },
        projection_dim=16,
    )
    CLIPModel(config).eval().save_pretrained(out)
    image_processor = CLIPImageProcessor(
        size={"shortest_edge": 32}, crop_size={"height": 32, "width": 32}
    )
    CLIPProcessor(image_processor=image_processor, tokenizer=tokenizer).save_pretrained(out)


def _siglip(out: Path, words: list[str]) -> None:
    from transformers import SiglipConfig, SiglipImageProcessor, SiglipModel

    tokenizer = _wordlevel_tokenizer(out / "_vocab", words)
    config = SiglipConfig(
        text_config={
            "vocab_size": len(tokenizer),
            "hidden_size": 16,
            "intermediate_size": 32,
            "num_hidden_layers": 1,
            "num_attention_heads": 2,
            "max_position_embeddings": 16,
            "projection_size": 16,
            "bos_token_id": 2,
            "eos_token_id": 2,
            "pad_token_id": 0,
        },
        vision_config={
            "hidden_size": 16,
            "intermediate_size": 32,
            "num_hidden_layers": 1,
            "num_attention_heads": 2,
            "image_size": 32,
            "patch_size": 8,
        },
    )
    SiglipModel(config).eval().save_pretrained(out)
    SiglipImageProcessor(size={"height": 32, "width": 32}).save_pretrained(out)
    tokenizer.model_max_length = 16
    tokenizer.save_pretrained(out)


# ---- full-size architectures (random weights) ------------------------------------------------
def _full_grounding_dino(out: Path, words: list[str]) -> None:
    from transformers import (
        GroundingDinoConfig,
        GroundingDinoForObjectDetection,
        GroundingDinoImageProcessor,
        GroundingDinoProcessor,
    )

    tokenizer = _bert_tokenizer(out / "_vocab", words)
    GroundingDinoForObjectDetection(GroundingDinoConfig()).eval().save_pretrained(out)
    GroundingDinoProcessor(
        image_processor=GroundingDinoImageProcessor(), tokenizer=tokenizer
    ).save_pretrained(out)


def _text_ids(tokenizer: Any) -> dict[str, Any]:
    return {
        "bos_token_id": tokenizer.bos_token_id,
        "eos_token_id": tokenizer.eos_token_id,
        "pad_token_id": tokenizer.pad_token_id,
    }


def _full_owlv2(out: Path, words: list[str]) -> None:
    from transformers import (
        Owlv2Config,
        Owlv2ForObjectDetection,
        Owlv2ImageProcessor,
        Owlv2Processor,
    )

    tokenizer = _clip_tokenizer(out / "_vocab")
    tokenizer.model_max_length = 16
    config = Owlv2Config(text_config=_text_ids(tokenizer), vision_config={"image_size": 960})
    Owlv2ForObjectDetection(config).eval().save_pretrained(out)
    processor = Owlv2ImageProcessor(size={"height": 960, "width": 960})
    Owlv2Processor(image_processor=processor, tokenizer=tokenizer).save_pretrained(out)


def _full_sam(out: Path, words: list[str]) -> None:
    from transformers import SamConfig, SamImageProcessor, SamModel, SamProcessor

    SamModel(SamConfig()).eval().save_pretrained(out)
    SamProcessor(image_processor=SamImageProcessor()).save_pretrained(out)


def _full_sam2(out: Path, words: list[str]) -> None:
    from transformers import Sam2Config, Sam2Model

    Sam2Model(Sam2Config()).eval().save_pretrained(out)
    (out / "preprocessor_config.json").write_text(
        json.dumps({"size": {"height": 1024, "width": 1024}}), encoding="utf-8"
    )


def _full_clip(out: Path, words: list[str]) -> None:
    from transformers import CLIPConfig, CLIPImageProcessor, CLIPModel, CLIPProcessor

    tokenizer = _clip_tokenizer(out / "_vocab")
    CLIPModel(CLIPConfig(text_config=_text_ids(tokenizer))).eval().save_pretrained(out)
    CLIPProcessor(image_processor=CLIPImageProcessor(), tokenizer=tokenizer).save_pretrained(out)


def _full_siglip(out: Path, words: list[str]) -> None:
    from transformers import SiglipConfig, SiglipImageProcessor, SiglipModel

    tokenizer = _wordlevel_tokenizer(out / "_vocab", words)
    text = {"bos_token_id": 2, "eos_token_id": 2, "pad_token_id": 0}
    SiglipModel(SiglipConfig(text_config=text)).eval().save_pretrained(out)
    SiglipImageProcessor().save_pretrained(out)
    tokenizer.model_max_length = 64
    tokenizer.save_pretrained(out)


_TINY = {
    "grounding-dino": _grounding_dino,
    "owlv2": _owlv2,
    "sam": _sam,
    "sam2": _sam2,
    "clip": _clip,
    "siglip": _siglip,
}
_FULL = {
    "grounding-dino": _full_grounding_dino,
    "owlv2": _full_owlv2,
    "sam": _full_sam,
    "sam2": _full_sam2,
    "clip": _full_clip,
    "siglip": _full_siglip,
}
