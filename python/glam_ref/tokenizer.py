"""The goal-text tokenizer: a small Hugging Face WordLevel `tokenizer.json`.

Lowercase normalizer; `Whitespace` pre-tokenizer (splits on whitespace and punctuation with the
regex `\\w+|[^\\w\\s]+`, so `tv_monitor` stays one word); unknown words map to `[UNK]`.
Ids: `[PAD]` 0, `[UNK]` 1, then the words below in order (all well below a backbone vocab of 160).
"""
from __future__ import annotations

from tokenizers import Tokenizer, normalizers, pre_tokenizers
from tokenizers.models import WordLevel

SPECIAL = ["[PAD]", "[UNK]"]
CATEGORIES = ["chair", "bed", "plant", "toilet", "tv_monitor", "sofa"]
SYNONYMS = ["tv", "monitor", "couch", "potted", "television", "armchair", "seat", "toilets", "plants",
            "chairs", "beds", "sofas"]
WORDS = [
    # articles, prepositions, connectives
    "a", "an", "the", "to", "for", "of", "in", "on", "at", "by", "with", "and", "or", "is", "are", "it",
    "near", "next", "beside", "behind", "front", "into", "inside", "from", "there", "that", "this",
    "me", "my", "please", "some", "any", "where", "which", "what",
    # verbs
    "find", "go", "navigate", "look", "search", "locate", "walk", "move", "reach", "get", "take",
    "show", "head", "approach", "stop",
    # rooms and places
    "kitchen", "bedroom", "bathroom", "living", "dining", "room", "hall", "hallway", "office",
    "house", "corridor", "door", "table", "window", "wall", "floor", "stairs",
    # modifiers
    "nearest", "closest", "big", "small", "red", "green", "blue", "white", "black", "other",
    # punctuation
    ".", ",", "?", "!", "-", "'",
]


def vocabulary() -> dict:
    words = SPECIAL + CATEGORIES + SYNONYMS + WORDS
    assert len(set(words)) == len(words), "duplicate vocabulary word"
    return {w: i for i, w in enumerate(words)}


def build_tokenizer() -> Tokenizer:
    tok = Tokenizer(WordLevel(vocabulary(), unk_token="[UNK]"))
    tok.normalizer = normalizers.Lowercase()
    tok.pre_tokenizer = pre_tokenizers.Whitespace()
    tok.add_special_tokens(SPECIAL)
    return tok


def encode(tok: Tokenizer, text: str) -> list[int]:
    return tok.encode(text, add_special_tokens=False).ids
