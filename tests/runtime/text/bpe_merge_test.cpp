// The shared rank-merge core: hand-made cases, then a comparison with a naive reference (rebuild the
// whole word after every merge) on random words and random merge tables.
#include "runtime/text/bpe_merge.h"

#include <gtest/gtest.h>

#include <map>
#include <random>
#include <string>
#include <utility>
#include <vector>

namespace svla::runtime::text {
namespace {

// A toy vocabulary over strings: ids for symbols, ranks for pairs.
struct Toy {
    std::vector<std::string> text;
    std::map<std::string, uint32_t> id;
    std::map<std::pair<uint32_t, uint32_t>, uint32_t> rank;

    uint32_t add(const std::string& s) {
        auto it = id.find(s);
        if (it != id.end()) return it->second;
        text.push_back(s);
        return id[s] = static_cast<uint32_t>(text.size() - 1);
    }
    void merge(const std::string& a, const std::string& b) {
        uint32_t r = static_cast<uint32_t>(rank.size());
        rank[{add(a), add(b)}] = r;
        add(a + b);
    }
    BpeMerge operator()(const BpeSymbol& l, const BpeSymbol& r) const {
        auto it = rank.find({l.id, r.id});
        if (it == rank.end()) return {};
        return {it->second, id.at(text[l.id] + text[r.id])};
    }
    std::vector<std::string> run(const std::string& word) {
        std::vector<BpeSymbol> syms;
        for (uint32_t i = 0; i < word.size(); i++) syms.push_back({add(std::string(1, word[i])), i, i + 1});
        std::vector<BpeMerge> pending;
        bpe_merge(syms, pending, *this);
        std::vector<std::string> out;
        for (const BpeSymbol& s : syms) {
            EXPECT_EQ(word.substr(s.begin, s.end - s.begin), text[s.id]);
            out.push_back(text[s.id]);
        }
        return out;
    }
    // The naive reference: scan all pairs, merge the first lowest, rebuild, repeat.
    std::vector<std::string> naive(const std::string& word) {
        std::vector<std::string> parts;
        for (char c : word) parts.push_back(std::string(1, c));
        while (true) {
            size_t best = parts.size();
            uint32_t best_rank = kNoMerge;
            for (size_t i = 0; i + 1 < parts.size(); i++) {
                auto a = id.find(parts[i]), b = id.find(parts[i + 1]);
                if (a == id.end() || b == id.end()) continue;
                auto r = rank.find({a->second, b->second});
                if (r != rank.end() && r->second < best_rank) {
                    best_rank = r->second;
                    best = i;
                }
            }
            if (best == parts.size()) return parts;
            std::vector<std::string> next(parts.begin(), parts.begin() + static_cast<ptrdiff_t>(best));
            next.push_back(parts[best] + parts[best + 1]);
            next.insert(next.end(), parts.begin() + static_cast<ptrdiff_t>(best) + 2, parts.end());
            parts = std::move(next);
        }
    }
};

using Parts = std::vector<std::string>;

TEST(BpeMerge, LeftmostWinsATie) {
    Toy t;
    t.merge("a", "a");
    EXPECT_EQ(t.run("aaa"), (Parts{"aa", "a"}));
    EXPECT_EQ(t.run("aaaa"), (Parts{"aa", "aa"}));
}

TEST(BpeMerge, LowestRankFirst) {
    Toy t;
    t.merge("b", "c");  // rank 0
    t.merge("a", "b");  // rank 1: never applies, "b" is gone
    EXPECT_EQ(t.run("abc"), (Parts{"a", "bc"}));
    EXPECT_EQ(t.run("ab"), (Parts{"ab"}));
}

TEST(BpeMerge, MergesChain) {
    Toy t;
    t.merge("a", "b");
    t.merge("ab", "c");
    t.merge("abc", "abc");
    EXPECT_EQ(t.run("abcabc"), (Parts{"abcabc"}));
    EXPECT_EQ(t.run("abcab"), (Parts{"abc", "ab"}));
}

TEST(BpeMerge, NothingToMerge) {
    Toy t;
    t.merge("x", "y");
    EXPECT_EQ(t.run("abc"), (Parts{"a", "b", "c"}));
    EXPECT_EQ(t.run("a"), (Parts{"a"}));
    EXPECT_TRUE(t.run("").empty());
}

TEST(BpeMerge, AgreesWithNaiveReferenceOnRandomTables) {
    std::mt19937 rng(7);
    for (int table = 0; table < 40; table++) {
        Toy t;
        const std::string alphabet = "abcd";
        std::vector<std::string> known;
        for (char c : alphabet) known.push_back(std::string(1, c));
        for (int m = 0; m < 30; m++) {
            std::string a = known[rng() % known.size()], b = known[rng() % known.size()];
            if (t.id.count(a + b) || (a + b).size() > 6) continue;
            t.merge(a, b);
            known.push_back(a + b);
        }
        for (int w = 0; w < 50; w++) {
            std::string word;
            size_t len = rng() % 24;
            for (size_t i = 0; i < len; i++) word += alphabet[rng() % alphabet.size()];
            ASSERT_EQ(t.run(word), t.naive(word)) << "table " << table << " word " << word;
        }
    }
}

}  // namespace
}  // namespace svla::runtime::text
